"""python -m hybrid_vs.experiments --scenario S --mode M --trials N --seed K --out DIR"""
import sys

from hybrid_vs.experiments.cli import main

sys.exit(main())
