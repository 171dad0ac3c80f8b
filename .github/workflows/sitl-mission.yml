# Fly a SITL mission in CI, as a user's repository does: auv-sitl is installed from its git URL
# (never `.`, which in your repository is your own project), the job fails when the mission's
# checks fail (auv-sitl run exits non-zero), and the run's MCAP log and report are kept as
# artifacts (open the log in Foxglove, or `auv-sitl plot` / `auv-sitl info` it).
# Copy this file into your repository, set AUV_SITL to where auv-sitl lives (a tag or commit),
# and MISSION to a shipped mission's name (`auv-sitl missions`) or your mission file's path;
# docs/missions.md explains the checks. Here it installs this repository at this commit.
name: sitl-mission

on:
  push:
  pull_request:

jobs:
  mission:
    runs-on: ubuntu-latest
    timeout-minutes: 20
    env:
      AUV_SITL: "auv-sitl @ git+${{ github.server_url }}/${{ github.repository }}@${{ github.sha }}"
      MISSION: quick_dive_turn
      # numba's compiled physics kernels, kept between jobs by the cache step below: a job whose
      # kernels are cached skips their first compile (≈ 11-16 s of CPU); numba checks each kernel
      # against its source's content hash, so a newer auv-sitl recompiles only what changed
      NUMBA_CACHE_DIR: ${{ github.workspace }}/.cache/numba
    steps:
      - uses: actions/checkout@v4          # your repository: your mission files, if any
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install auv-sitl
        run: python -m pip install "$AUV_SITL"
      - uses: actions/cache@v4
        with:
          path: .cache/numba
          key: auv-sitl-kernels-${{ runner.os }}-${{ runner.arch }}-${{ github.sha }}
          restore-keys: auv-sitl-kernels-${{ runner.os }}-${{ runner.arch }}-
      - name: Fly the mission
        run: auv-sitl run "$MISSION" --log logs/ci_mission.mcap --summary-json logs/ci_mission.json --gcs none
      - name: Figures
        if: always()
        run: auv-sitl plot logs/ci_mission.mcap -o logs/figures || true
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: sitl-mission-log
          path: logs/
