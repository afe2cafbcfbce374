import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
pytest.register_assert_rewrite("golden", "graphs", "reference")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def paper_path() -> Path:
    return ROOT / "examples" / "paper_6dof.toml"
