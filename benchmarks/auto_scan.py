"""Plain ``lowthrust solve FILE`` (``auto``) over families of problems nobody tuned: what a user gets.

Each case is a problem file written here from a shipped one with one number changed (the thrust
of the GEO transfer in model ``mee``, the duration of the power-limited transfer) or from a
held-back-style file (a circularisation of an elliptic LEO at 50 N: minimum fuel at fixed times
down to just above its minimum time; the shipped Earth -> Venus rendezvous of 2 to 5 revolutions
without their method). Each is solved by ``lowthrust solve FILE --no-plots`` in a
fresh process; the table gives the exit status, the answer's status and objective, the stage that
won and what the direct stage alone gave, the shared verifier's verdict where ``../shared`` is
there, and the wall time of the whole command. Written to ``docs/results/auto_scan.md``.

    python benchmarks/auto_scan.py [--families geo_thrust power_duration circularise_fuel venus_revolutions
                                               earth_mars_dates leo_plane_change leo_0.5N
                                               circularise_time gto_geo_thrust]
                                   [--out FILE]
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VERIFIER = ROOT.parent / "shared" / "verify" / "verify_solution.py"

CIRCULARISE_FUEL = ((ROOT / "problems" / "circularise_50N.toml").read_text()
                    .replace('name = "final_time"', 'name = "fuel"').replace("free = true", "value_h = {hours}")
                    .replace("step = 120.0", "step = 60.0"))


def geo_thrust(thrust: float) -> str:
    text = (ROOT / "problems" / "geo_3N_mee.toml").read_text()
    text = re.sub(r"^thrust = 3\.0.*$", f"thrust = {thrust}", text, flags=re.M)
    # the file's guess is for 3 N: scaled with the thrust, as a user would write it
    return re.sub(r"^guess = 1\.0e6.*$", f"guess = {1.0e6 * 3.0 / thrust:.6g}", text, flags=re.M)


def power_duration(T: float) -> str:
    text = (ROOT / "problems" / "power_T1.741.toml").read_text().replace('method = "mlm"', "")
    return re.sub(r"(\[final\][^\n]*\nvalue\s*=\s*)[0-9.]+", lambda m: m.group(1) + repr(T), text)


def venus_revolutions(n: int) -> str:
    """The shipped Earth -> Venus minimum-fuel rendezvous of ``n`` revolutions without its method."""
    return (ROOT / "problems" / f"earth_venus_fuel_{n}rev.toml").read_text().replace('method = "indirect"', "")


def earth_mars_dates(departure: str, tof: float, thrust: float) -> str:
    """The shipped Earth -> Mars rendezvous (DE440) at another departure date, time of flight and
    thrust: what a user of the 2030s windows would type."""
    text = (ROOT / "problems" / "earth_mars_2033.toml").read_text()
    text = re.sub(r'^epoch = .*$', f'epoch = "{departure}T00:00:00 TDB"', text, flags=re.M)
    text = re.sub(r"^value_d = .*$", f"value_d = {tof}", text, flags=re.M)
    return re.sub(r"^thrust = 0\.5.*$", f"thrust = {thrust}", text, flags=re.M)


def circularise_time(thrust: float, ra_km: float) -> str:
    """The shipped minimum-time circularisation at another thrust and apoapsis (circularised there):
    the one-to-three-revolution class on which a direct method alone lands above the optimum."""
    text = (ROOT / "problems" / "circularise_50N.toml").read_text()
    text = re.sub(r"^thrust = 50\.0.*$", f"thrust = {thrust}", text, flags=re.M)
    text = text.replace("ra_km = 9000.0", f"ra_km = {ra_km}").replace("a_km = 9000.0", f"a_km = {ra_km}")
    return re.sub(r"^name = .*$", f'name = "Circularisation 7000 x {ra_km:g} km, {thrust:g} N"', text, count=1,
                  flags=re.M)


def gto_geo_thrust(thrust: float) -> str:
    """The shipped GTO -> GEO minimum-time transfer (28.5 deg to 0) at another thrust, its step
    scaled with the revolutions' length as a user would (the file's 1800 s at 1 N)."""
    text = (ROOT / "problems" / "gto_geo_1N_min_time.toml").read_text()
    text = re.sub(r"^thrust = 1\.0 .*$", f"thrust = {thrust}", text, flags=re.M)
    return re.sub(r"^name = .*$", f'name = "GTO to GEO, {thrust:g} N: minimum time"', text, count=1, flags=re.M)


def leo_raise(thrust: float, plane_change_deg: float) -> str:
    """A circular LEO raise 6878 -> 7878 km from 28.5 deg with a plane change (node fixed), minimum
    time, 600 s steps: the many-revolution plane-change class (Edelbaum's), written from the shipped
    circularisation as a user would."""
    text = (ROOT / "problems" / "circularise_50N.toml").read_text()
    text = re.sub(r"^thrust = 50\.0.*$", f"thrust = {thrust}", text, flags=re.M)
    text = text.replace("rp_km = 7000.0\nra_km = 9000.0\ni_deg = 0.0",
                        "a_km = 6878.0\ne = 0.0\ni_deg = 28.5\nraan_deg = 0.0\nargp_deg = 0.0")
    text = text.replace("a_km = 9000.0\ne = 0.0\ni_deg = 0.0",
                        f"a_km = 7878.0\ne = 0.0\ni_deg = {28.5 + plane_change_deg}\nraan_deg = 0.0")
    text = re.sub(r"^name = .*$", f'name = "LEO raise 6878 -> 7878 km, {plane_change_deg:g} deg, {thrust:g} N"', text,
                  count=1, flags=re.M)
    return text.replace("step = 120.0", "step = 600.0")


FAMILIES = {
    "geo_thrust": [(f"GEO mee {t:g} N, minimum time", geo_thrust(t)) for t in (24.0, 12.0, 6.0, 3.0, 1.5)],
    "power_duration": [(f"power-limited T = {T:g}", power_duration(T)) for T in (1.0, 2.5, 4.0, 6.0, 8.0, 10.0)],
    "circularise_fuel": [(f"circularisation 50 N, fuel in {h:g} h", CIRCULARISE_FUEL.format(hours=h))
                         for h in (4.17, 4.5, 5.35, 6.0)],
    "earth_mars_dates": [(f"Earth -> Mars at DE440 dates, depart {d}, {tof:g} d, {T:g} N, minimum fuel",
                          earth_mars_dates(d, tof, T))
                         for d, tof, T in (("2030-09-01", 400.0, 0.5), ("2031-01-15", 450.0, 0.25),
                                           ("2032-11-01", 330.0, 0.5), ("2033-03-01", 500.0, 1.0),
                                           ("2035-04-01", 420.0, 0.5), ("2035-08-01", 600.0, 0.25))],
    "leo_plane_change": [(f"LEO raise 6878 -> 7878 km, {di:g} deg, {T:g} N, minimum time", leo_raise(T, di))
                         for T, di in ((20.0, 10.0), (10.0, 10.0), (5.0, 10.0), (2.0, 10.0), (1.0, 10.0),
                                       (5.0, 0.0), (5.0, 5.0), (5.0, 20.0))],
    "circularise_time": [(f"circularisation 7000 x {ra:g} km, {T:g} N, minimum time", circularise_time(T, ra))
                         for T, ra in ((20.0, 9000.0), (35.0, 9000.0), (80.0, 9000.0), (150.0, 9000.0),
                                       (50.0, 12000.0), (50.0, 7500.0))],
    "gto_geo_thrust": [(f"GTO -> GEO {T:g} N, minimum time", gto_geo_thrust(T)) for T in (10.0, 5.0, 2.0)],
    "leo_0.5N": [("LEO raise 6878 -> 7878 km, 10 deg, 0.5 N, minimum time", leo_raise(0.5, 10.0))],
    "venus_revolutions": [(f"Earth -> Venus rendezvous, {n} revolutions, minimum fuel", venus_revolutions(n))
                          for n in (2, 3, 4, 5)],
}


def run_case(label, text, work: Path) -> dict:
    f = work / (re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_") + ".toml")
    f.write_text(text)
    out = work / f.stem
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "lowthrust.cli", "solve", str(f), "--no-plots", "--out", str(out)],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    row = {"case": label, "exit": proc.returncode, "wall": wall}
    sol_path = out / "solution.json"
    if not sol_path.is_file():
        row["status"] = "no file: " + (proc.stderr.strip().splitlines() or ["?"])[-1]
        return row
    d = json.loads(sol_path.read_text())
    auto = d.get("extra", {}).get("auto", {})
    direct = next((s for s in auto.get("stages", []) if s["stage"] == "direct"), {})
    indirect = [s for s in auto.get("stages", []) if s["stage"] == "indirect"]
    row.update(status=d["status"], objective=d["objective"]["value"], name=d["objective"]["name"],
               chosen=auto.get("chosen", d.get("method")), direct_status=direct.get("status"),
               direct_objective=direct.get("objective"),
               indirect_status="; ".join(s.get("status", "") + (f" ({s['error']})" if s.get("error") else "")
                                         for s in indirect) or "not run")
    if VERIFIER.is_file():
        v = subprocess.run([sys.executable, str(VERIFIER), str(sol_path)], capture_output=True, text=True)
        row["shared_verifier"] = "OK" if v.returncode == 0 else "FAILS"
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="*", default=["geo_thrust", "power_duration", "circularise_fuel"],
                    choices=list(FAMILIES))
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "auto_scan.md"))
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for fam in args.families:
            for label, text in FAMILIES[fam]:
                row = run_case(label, text, Path(tmp))
                rows.append(row)
                print(json.dumps(row), flush=True)
    lines = ["# Plain `lowthrust solve FILE` (auto) over families of problems", "",
             f"Written by `python benchmarks/auto_scan.py --families {' '.join(args.families)}` on "
             f"{datetime.date.today().isoformat()} ({platform.machine()}, Python {platform.python_version()}): "
             "each case a fresh `lowthrust solve FILE --no-plots`; wall time of the whole command (compile cache "
             "as the machine had it). Objectives in the file's units (s, kg, AU^2/TU^3).", "",
             "| case | exit | status | objective | answer from | direct stage alone | indirect stage | shared verifier "
             "| wall [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        obj = f"{r['objective']:.10g}" if "objective" in r else "—"
        direct = (f"{r['direct_objective']:.10g} ({r['direct_status']})" if r.get("direct_objective") is not None
                  else (r.get("direct_status") or "—"))
        lines.append(f"| {r['case']} | {r['exit']} | {r.get('status')} | {obj} | {r.get('chosen', '—')} | {direct} | "
                     f"{r.get('indirect_status', '—')} | {r.get('shared_verifier', 'not run')} | {r['wall']:.1f} |")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
