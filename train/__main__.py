import sys

from ccgp_torch.cli import main

sys.exit(main(["train", *sys.argv[1:]]))
