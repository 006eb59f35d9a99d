"""The README's FMPy example is exactly the file the tests run (tests/python/readme_example.py)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_embeds_the_tested_example_verbatim():
    readme = (ROOT / "README.md").read_text()
    example = (ROOT / "tests/python/readme_example.py").read_text()
    assert "```python\n" + example + "```" in readme, (
        "README.md's FMPy example differs from tests/python/readme_example.py: paste the file "
        "into the README's ```python block again")
