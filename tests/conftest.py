import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))   # numpy_reference (the independent oracle)
