"""``python -m spot_framework.cli``."""

from spot_framework.cli import main

main()
