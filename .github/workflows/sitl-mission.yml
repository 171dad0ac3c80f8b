# Fly a SITL mission in CI: the job fails when the mission's checks fail (auv-sitl run exits
# non-zero), and the run's MCAP log and report are kept as artifacts (open the log in Foxglove,
# or `auv-sitl plot` / `auv-sitl info` it). Copy this file into your own repository and point
# MISSION at your mission file; docs/missions.md explains the checks.
name: sitl-mission

on:
  push:
  pull_request:

jobs:
  mission:
    runs-on: ubuntu-latest
    timeout-minutes: 20
    env:
      MISSION: missions/quick_dive_turn.csv
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install auv-sitl
        run: python -m pip install -e '.[test]'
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
