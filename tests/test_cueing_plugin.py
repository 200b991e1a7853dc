"""A third cueing algorithm from outside the package: one module plus one registry line.

The module below (a plain-Python proportional surge cue, no tilt) lives in a directory of
its own; the registry line is an entry point of group ``washout_sim.cueing`` in a
``.dist-info`` beside it, what ``pip install`` of a package declaring
``[project.entry-points."washout_sim.cueing"] gentle = "gentle_cueing:SPEC"`` leaves.
Nothing of washout_sim is edited. The CLI then flies it (a real JSBSim scenario, its
preset named like ``paper``), and reads the recording back for the metrics and figures,
which show the missing tilt as missing.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
from conftest import run_cli

from washout_sim.record import read_recording

PLUGIN = '''
"""A toy cueing algorithm: surge displacement proportional to the surge specific force."""

from dataclasses import dataclass

import numpy as np

from washout_sim.cueing import AlgorithmSpec, CueingAlgorithm
from washout_sim.infra.layout import Layout
from washout_sim.infra.toml_reader import TableReader


@dataclass(frozen=True)
class GentleParams:
    gain_m_per_mps2: float = 0.01
    algorithm: str = "gentle"
    base: str = "gentle"
    tilt_rate_limit_rad_s: float = 0.0  # no tilt coordination


class GentleCueing(CueingAlgorithm):
    name = "gentle"
    layout = Layout("gentle", [("position_B", 3), ("attitude", 3)])
    record_fields = (("position", "position_B"), ("attitude", "attitude"))

    def __init__(self, params, dt, geometry=None):
        self.params, self.out = params, self.layout.zeros()

    def reset(self, f_A=None, w_A=None):
        self.out[:] = 0.0
        return f_A is not None and bool(np.isfinite(f_A).all())

    def step(self, f_A, w_A):
        if not (np.isfinite(f_A).all() and np.isfinite(w_A).all()):
            return True
        self.view()["position_B"][0] = self.params.gain_m_per_mps2 * float(f_A[0])
        return False

    def apply_limit(self, scale):
        pass


def _from_dict(data, *, file=None, text=None):
    r = TableReader(data, file=file, text=text)
    r.string("algorithm", "gentle")
    r.string("base", "gentle")
    t = r.table("gentle")
    p = GentleParams(gain_m_per_mps2=t.number("gain_m_per_mps2", 0.01))
    t.check_unknown()
    r.check_unknown()
    return p


SPEC = AlgorithmSpec(
    name="gentle",
    presets={"gentle": GentleParams()},
    params_from_dict=_from_dict,
    params_to_dict=lambda p: {
        "algorithm": "gentle", "base": "gentle", "gentle": {"gain_m_per_mps2": p.gain_m_per_mps2}
    },
    make=GentleCueing,
)
'''


def _install(site):
    """The plug-in as pip would leave it: the module and its distribution's metadata."""
    (site / "gentle_cueing.py").write_text(textwrap.dedent(PLUGIN))
    info = site / "gentle_cueing-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: gentle-cueing\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[washout_sim.cueing]\ngentle = gentle_cueing:SPEC\n")


def test_a_plugin_algorithm_is_flown_through_the_cli_and_read_back(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    _install(site)
    env = {"PYTHONPATH": str(site)}
    out = tmp_path / "gentle.mcap"
    res = run_cli(
        "fly", "pull-up", "--washout", "gentle", "-o", str(out), "--rerun", "off", "-q",
        cwd=tmp_path, env_extra=env,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    rec = read_recording(out)
    assert json.loads(rec.metadata["run"]["washout.algorithm"]) == "gentle"
    cmd = rec.signals["/washout/command"]
    assert set(cmd) == {"position", "attitude", "input_fault"}  # its fields, no tilt
    surge = rec.signals["/aircraft/cues"]["specific_force"][:, 0]
    np.testing.assert_allclose(cmd["position"][:, 0], 0.01 * surge, atol=1e-12)
    assert np.ptp(cmd["position"][:, 0]) > 0.0  # the pull-up's surge moved it

    # A file naming it, with a key of its own checked like any other algorithm's.
    w = tmp_path / "g.toml"
    w.write_text('algorithm = "gentle"\n[gentle]\ngain = 0.02\n')
    bad = run_cli("fly", "pull-up", "--washout", str(w), "-o", str(tmp_path / "b.mcap"),
                  cwd=tmp_path, env_extra=env)  # fmt: skip
    assert bad.returncode == 2 and "gentle.gain" in bad.stderr and "Traceback" not in bad.stderr

    metrics = run_cli("metrics", str(out), "--json", cwd=tmp_path, env_extra=env)
    assert metrics.returncode == 0, metrics.stderr
    doc = json.loads(metrics.stdout)
    assert doc["algorithm"] == "gentle"
    figures = run_cli("figures", str(out), "-o", str(tmp_path / "fig"), cwd=tmp_path, env_extra=env)
    assert figures.returncode == 0, figures.stderr
    assert (tmp_path / "fig" / "pull-up-tilt.png").is_file()  # drawn without a tilt


def test_without_the_plugin_its_name_is_an_unknown_preset(tmp_path):
    res = run_cli("fly", "pull-up", "--washout", "gentle", "-o", str(tmp_path / "x.mcap"),
                  cwd=tmp_path)  # fmt: skip
    assert res.returncode == 2
    assert "unknown washout preset 'gentle'" in res.stderr and "paper" in res.stderr
