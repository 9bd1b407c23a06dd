"""The catalogue as a whole: its size, and ids unique across modules."""
from tests.conftest import robustness_cases


def test_catalogue_size_and_unique_ids():
    found = robustness_cases()
    ids = [c.id for cases in found.values() for c in cases]
    assert len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)
    assert len(ids) >= 150, len(ids)
