# Usage: PYTHONPATH=src python docs/realtime_checks/first_step.py NEW_FOLDER  (exits at the first step)
# Seconds from process start to the first loop step of `netfeat run --quick --workers 1` (CPU and wall).
import os, sys, time
with open(f"/proc/{os.getpid()}/stat") as f:
    start_ticks = int(f.read().split(")")[1].split()[19])
boot = float(open("/proc/uptime").read().split()[0])
hz = os.sysconf("SC_CLK_TCK")
wall0 = time.time() - (boot - start_ticks / hz)  # wall clock at process start
import netfeat.simulation.loop as L
orig = L.TrialLoop.advance
def advance(self, *a, **k):
    if not getattr(L, "_first_seen", False):
        L._first_seen = True
        print(f"FIRST STEP: {time.time() - wall0:.2f} s wall, {time.process_time():.2f} s CPU since start", file=sys.stderr, flush=True)
        os._exit(0)
    return orig(self, *a, **k)
L.TrialLoop.advance = advance
from netfeat.cli import main
sys.exit(main(["run", "--quick", "--workers", "1", "--no-progress", "--out", sys.argv[1]]))
