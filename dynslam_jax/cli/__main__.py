"""``python -m dynslam_jax.cli``."""

from . import main

main()
