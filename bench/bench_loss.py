"""Wall time of a lockstep short_dive run (240 s simulated): direct, through the chaos proxy with
no impairment (the proxy's own hop: two more processes' wake-ups a step), and through it with 10 %
loss each way, 5 % duplication, 5 % reordering (seed 1); twice each, interleaved: the cost of loss
with the adaptive resend timeout is "impaired" against "proxy" (docs/robustness.md "Loss").

    python bench/bench_loss.py
"""
import subprocess
import sys

from sitl.harness.launcher import free_udp_port

PY = sys.executable


IMPAIRMENT = {"proxy": ["--drop", "0", "--dup", "0", "--reorder", "0"],
              "impaired": ["--drop", "0.1", "--dup", "0.05", "--reorder", "0.05"]}


def run(mode: str) -> list[str]:
    """The simulator's summary lines (steps and wall time; link counters)."""
    sp = free_udp_port()
    sim = subprocess.Popen([PY, "-m", "sitl", "--hil", f"udp:127.0.0.1:{sp}", "--duration", "250",
                            "--log", f"/tmp/bench_loss_{mode}.mcap"],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ap_port, proxy = sp, None
    if mode in IMPAIRMENT:
        ap_port = free_udp_port()
        proxy = subprocess.Popen([PY, "-m", "sitl.sim.chaos", "--listen", f"udp:127.0.0.1:{ap_port}",
                                  "--to", f"udp:127.0.0.1:{sp}", *IMPAIRMENT[mode], "--seed", "1"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ap = subprocess.Popen([PY, "-m", "autopilot", "--hil", f"udp:127.0.0.1:{ap_port}", "--mission",
                           "tests/missions/short_dive.csv", "--auto-arm", "--max-rpm", "2200", "--fin-max-deg", "15",
                           "--gcs", "none"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out, _ = sim.communicate(timeout=900)
    ap.terminate()
    ap.wait()
    if proxy is not None:
        proxy.terminate()
        proxy.wait()
    return [line.strip() for line in out.splitlines() if "steps, t =" in line or "link:" in line]


if __name__ == "__main__":
    for _ in range(2):
        for mode in ("clean", "proxy", "impaired"):
            print(f"{mode:8s}", " | ".join(run(mode)), flush=True)
