"""`python -m escli`: the same command as `es`."""

from escli.cli import main

main()
