"""The catalog of the study's names: every method has what every stage asks of it."""

from __future__ import annotations

import subprocess
import sys

from pipeline import catalog


def test_every_method_has_a_colour_a_description_and_a_recorded_column():
    methods = set(catalog.METHOD_ORDER)
    assert set(catalog.METHOD_COLOURS) == set(catalog.METHOD_ABOUT) == set(catalog.RECORDED_COLUMN) == methods
    assert len(set(catalog.METHOD_COLOURS.values())) == len(methods)
    assert catalog.METHOD_ORDER[:4] == catalog.THESIS_METHODS and catalog.CV_METHOD in methods
    assert {m for m, _ in catalog.PER_TRIAL_TABLES} == set(catalog.THESIS_METHODS)


def test_the_catalog_imports_nothing_heavy():
    # Snakemake reads it while it builds the DAG.
    code = "import sys, pipeline.catalog; print(sorted(m for m in ('numpy', 'polars', 'scipy', 'mujoco') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"
