import logging
import sys

from fabric.service import import_in_background


def test_background_import_loads_every_module_and_logs_one_that_fails(tmp_path, monkeypatch,
                                                                      caplog):
    (tmp_path / "preload_probe_a.py").write_text("VALUE = 1\n")
    (tmp_path / "preload_probe_b.py").write_text("VALUE = 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    names = ["preload_probe_a", "preload_probe_missing", "preload_probe_b"]
    for name in names:
        monkeypatch.delitem(sys.modules, name, raising=False)
    with caplog.at_level(logging.WARNING, logger="fabric.service"):
        thread = import_in_background(names)
        thread.join(timeout=10)
    assert not thread.is_alive() and thread.daemon
    assert sys.modules["preload_probe_a"].VALUE == 1
    assert sys.modules["preload_probe_b"].VALUE == 2  # the failure before it stopped nothing
    assert "preload_probe_missing" in caplog.text
