"""The build: in-source configuration is refused, and install puts the plugin
where LAMMPS_PLUGIN_PATH can name it (issue 11)."""

import shutil
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_in_source_build_is_refused(tmp_path):
    shutil.copy(REPO / "CMakeLists.txt", tmp_path / "CMakeLists.txt")
    p = subprocess.run(["cmake", "-S", str(tmp_path), "-B", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode != 0 and "in-source builds are refused" in p.stderr, p.stderr[-1000:]


def test_install_puts_the_plugin_in_lib_lammps_plugins(tmp_path):
    build = REPO / "build"
    assert (build / "plugins" / "peri_unsatplugin.so").exists(), "make build first"
    p = subprocess.run(["cmake", "--install", str(build), "--prefix", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-1000:]
    assert (tmp_path / "lib" / "lammps" / "plugins" / "peri_unsatplugin.so").is_file()
