"""Every ```python snippet of docs/python.md runs, in order, in one namespace, from the
repository's root (as the page says), writing its figures into a temporary folder."""
import os
import re

from conftest import SOURCE

DOC = SOURCE / "docs/python.md"


def snippets():
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_docs_python_snippets_run(tmp_path, monkeypatch, capsys):
    blocks = snippets()
    assert len(blocks) >= 8
    monkeypatch.chdir(SOURCE)
    monkeypatch.setenv("AXISID_DOC_OUT", str(tmp_path))
    namespace = {"__name__": "__docs__"}
    for k, code in enumerate(blocks):
        exec(compile(code, f"docs/python.md snippet {k + 1}", "exec"), namespace)
    for fig in ("python_velocity.png", "python_position.png", "python_wrist.png", "theta5.json"):
        assert (tmp_path / fig).stat().st_size > 1000, fig
    printed = capsys.readouterr().out
    assert "fit:" in printed and "refused: reversed" in printed
    # The walkthrough's fit recovers the axis it claims to.
    fitted, truth = namespace["fitted"], namespace["truth"]
    for name in ("K", "w0", "k", "T"):
        assert abs(fitted[name] / truth[name] - 1) < 0.02, name
