"""The labelled stand-in for the PR2 experiment (Fig. 6): see ``newtonian_vae.standin``.

python benchmarks/recorded_standin.py --seed S --json PATH [--epochs E] [--out DIR]
"""

import sys

from newtonian_vae.standin import main

if __name__ == "__main__":
    sys.exit(main())
