"""Write results/comparison.md from the committed reports (results/*/report.json), without
solving again (`hatopt compare` solves): run after regenerating any of them.

    python scripts/comparison_table.py
"""

from __future__ import annotations

import json
from pathlib import Path

from hatopt.outputs.files import write_text
from hatopt.outputs.report import comparison_markdown

RESULTS = Path(__file__).resolve().parents[1] / "results"

if __name__ == "__main__":
    reports = [json.loads(path.read_text()) for path in sorted(RESULTS.glob("*/report.json"))]
    write_text(RESULTS / "comparison.md", comparison_markdown(reports))
    print(f"wrote {RESULTS / 'comparison.md'} ({len(reports)} problems)")
