"""Tests read the real logs from the offline mirror (``../shared/data`` beside the project)
unless WALKTRAJ_DATA_MIRROR already names one; they never download."""
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTDATA = Path(__file__).resolve().parent / "data"

if not os.environ.get("WALKTRAJ_DATA_MIRROR"):
    default = ROOT.parent / "shared" / "data"
    if default.is_dir():
        os.environ["WALKTRAJ_DATA_MIRROR"] = str(default)
os.environ.setdefault("MPLBACKEND", "Agg")
