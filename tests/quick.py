"""A configuration quick to compile and run, for tests of what is around the classifier (caches,
interruption, output files) rather than of its labels: a short window, nearest association, the
threshold labeller, no map pass. The same as Params keywords and as CLI flags."""

QUICK = dict(window=4, association="nearest", solver="threshold", map_labels=False)
QUICK_FLAGS = ["--window", "4", "--association", "nearest", "--solver", "threshold", "--no-map-labels"]
