"""The FMU cache is keyed on everything that shapes the FMU: editing the case, a file it references
(the survey) or any model/fmu source gives a new key, so a stale FMU is never reused."""
from __future__ import annotations

from pathlib import Path

from drillstring.fmu.cache import cache_inputs, cache_key, cached_fmu
from drillstring.model.case_load import EXAMPLES_DIR

ROOT = Path(__file__).resolve().parent.parent


def _case_with_survey_file(tmp_path: Path) -> Path:
    text = (EXAMPLES_DIR / "paper-3d.toml").read_text()
    assert 'survey_file = "paper-3d-survey.csv"' in text  # the example references its survey
    (tmp_path / "paper-3d-survey.csv").write_bytes((EXAMPLES_DIR / "paper-3d-survey.csv").read_bytes())
    case = tmp_path / "mine.toml"
    case.write_text(text)
    return case


def test_key_covers_the_case_its_survey_and_all_model_and_fmu_sources(tmp_path):
    case = _case_with_survey_file(tmp_path)
    files = set(cache_inputs(case))
    assert case in files and tmp_path / "paper-3d-survey.csv" in files
    expected = {p for d in ("model", "fmu") for p in (ROOT / d).rglob("*")
                if p.suffix in (".py", ".c", ".h") and "__pycache__" not in p.parts}
    assert expected - files == set()


def test_editing_the_survey_file_gives_a_new_fmu(tmp_path, monkeypatch):
    case = _case_with_survey_file(tmp_path)
    exports = []
    monkeypatch.setattr("drillstring.fmu.cache.export_fmu",
                        lambda c, out, *a: exports.append(Path(out).write_bytes(b"fmu") and out))
    first = cached_fmu(case, tmp_path / "cache", 2)
    assert cached_fmu(case, tmp_path / "cache", 2) == first and len(exports) == 1  # reused
    survey = tmp_path / "paper-3d-survey.csv"
    survey.write_text(survey.read_text().replace("\n360,40,0", "\n360,40.5,0", 1))
    assert survey.read_text() != (EXAMPLES_DIR / "paper-3d-survey.csv").read_text()
    second = cached_fmu(case, tmp_path / "cache", 2)
    assert second != first and len(exports) == 2  # re-exported


def test_options_and_case_text_change_the_key(tmp_path):
    case = _case_with_survey_file(tmp_path)
    k = cache_key(case, fmi_version=2, n_modes=None)
    assert cache_key(case, fmi_version=3, n_modes=None) != k
    assert cache_key(case, fmi_version=2, n_modes=12) != k
    case.write_text(case.read_text() + "\n# a comment\n")
    assert cache_key(case, fmi_version=2, n_modes=None) != k
