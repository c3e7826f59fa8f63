"""PyGeM's own FFD tests run against crusher.pygem.FFD: they read their data from
`tests/test_datasets/...` relative to the working directory, as in PyGeM's checkout, so each
test runs from this folder."""

import pathlib

import pytest

HERE = pathlib.Path(__file__).parent


@pytest.fixture(autouse=True)
def _run_from_pygem_checkout_layout(monkeypatch):
    monkeypatch.chdir(HERE)
