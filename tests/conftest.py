import pytest

# Tests never write into the repository's data/ or reports/.
@pytest.fixture
def isolated_dirs(tmp_path, monkeypatch):
    data, reports = tmp_path / "data", tmp_path / "reports"
    monkeypatch.setenv("PEDPHONE_DATA", str(data))
    monkeypatch.setenv("PEDPHONE_REPORTS", str(reports))
    return data, reports
