"""`python -m motionuq ...`: the `motionuq` command."""

from motionuq.cli import main

main()
