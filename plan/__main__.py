import sys

from ccgp_torch.cli import main

sys.exit(main(["plan", *sys.argv[1:]]))
