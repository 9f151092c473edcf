"""Print the medians criterion measured (run `cargo bench` first).

Usage: python3 benches/report.py [target/criterion]
"""

import json
import sys
from pathlib import Path


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion")
    rows = []
    for est in sorted(root.glob("**/new/estimates.json")):
        median = json.loads(est.read_text())["median"]
        name = "/".join(est.parent.parent.relative_to(root).parts)
        lo = median["confidence_interval"]["lower_bound"]
        hi = median["confidence_interval"]["upper_bound"]
        rows.append((name, median["point_estimate"], lo, hi))
    if not rows:
        sys.exit(f"no criterion estimates under {root}: run `cargo bench` first")
    width = max(len(r[0]) for r in rows)
    for name, point, lo, hi in rows:
        print(
            f"{name:<{width}}  median {point / 1e3:8.2f} µs  (95% CI {lo / 1e3:.2f}-{hi / 1e3:.2f})"
        )


if __name__ == "__main__":
    main()
