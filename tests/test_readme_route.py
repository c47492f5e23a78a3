"""The README's Python route runs as written: its code block, executed in a temporary folder."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _block(heading: str) -> str:
    """The first ```python block after ``heading`` in the README."""
    text = README.read_text(encoding="utf-8")
    section = text[text.index(heading) :]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match is not None, f"no Python block under {heading!r}"
    return match.group(1)


def test_the_python_route_writes_the_run_s_outputs(tmp_path, monkeypatch, capsys):
    code = _block("## From Python to figures and a replay").replace('"t_end": 2.0', '"t_end": 0.2')
    assert '"t_end": 0.2' in code
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    folder = tmp_path / "runs" / "my-table"
    for name in ("result.npz", "metadata.json", "metrics.json", "replay.html"):
        assert (folder / name).is_file(), name
    assert "controller fnn-smc-sampled" in capsys.readouterr().out


def test_the_readme_s_pattern_and_held_orientation_run_as_written(tmp_path, monkeypatch, capsys):
    heading = "## Tasks on a surface"
    code = _block(heading).replace('"t_end": 3.0', '"t_end": 0.3')
    assert '"t_end": 0.3' in code
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "runs" / "ur5-raster" / "metrics.json").is_file()
    section = README.read_text(encoding="utf-8").split(heading, 1)[1]
    orientation = re.findall(r"```python\n(.*?)```", section, re.S)[1]
    exec(compile(orientation, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()[-1]
    assert printed.startswith("3 [") and all(abs(float(x)) < 1e-9 for x in printed[3:-1].split())
