"""``benchmarks/label_pons_sets.py`` labels Pons' raw files as his published labels have
them, and goes on where it stopped."""

from __future__ import annotations

import pytest
from benchmark_script import load_benchmark
from pons_sets import PONS


@pytest.mark.skipif(not (PONS / "labels").is_dir(), reason=f"Pons' sets not found at {PONS}")
def test_the_labels_made_here_are_the_published_ones(tmp_path):
    labeller = load_benchmark("label_pons_sets")
    assert labeller.main([str(PONS), str(tmp_path), "--sets", "Test_L3_R1,Test_L2_R1",
                          "--limit", "6"]) == 0
    assert labeller.main([str(PONS), str(tmp_path), "--sets", "Test_L3_R1", "--limit",
                          "10"]) == 0  # goes on from row 7
    for name, rows in (("Test_L3_R1", 10), ("Test_L2_R1", 6)):
        made = (tmp_path / "labels" / f"{name}.tsv").read_text().split("\n")
        published = (PONS / "labels" / f"{name}.tsv").read_text().split("\n")
        assert made[:rows + 1] == published[:rows + 1]
        assert (tmp_path / name).read_text() == (PONS / name).read_text()
