"""The table of malformed mission (.csv), plan (.plan), vehicle (.toml) and parameter (.parm) files
and bad flags, with the one-line error `auv-sitl run` must print for each, before it starts anything. Used by `test_malformed_inputs.py` and rendered into
`docs/robustness.md` by ``python -m tests.robustness.malformed_cases`` (the test checks the doc
is up to date). In the messages, ``{file}`` stands for the path of the file given."""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ETV_TOML = (ROOT / "sitl" / "plant" / "vehicles" / "etv.toml").read_text()
GOOD_CSV = "t,rpm,heading_deg,depth_m\n0,880,90,5\n"
DOC = ROOT / "docs" / "robustness.md"
BEGIN, END = "<!-- malformed-cases:begin -->", "<!-- malformed-cases:end -->"


@dataclass(frozen=True)
class Case:
    name: str
    kind: str            # "mission", "plan", "vehicle", "param" (an autopilot parameter file)
    text: str            # the file's content
    message: str         # the whole stderr line, {file} = the path; a final "…" = the line starts so
    what: str            # what is wrong, for the doc table
    flags: tuple[str, ...] = ()   # more `auv-sitl run` flags ({file}: the file, {dir}: a scratch directory)


def _plan(items: list, home: object = (47.6, -122.3, 0), **top) -> str:
    doc = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
           "mission": {"version": 2, "items": items, "plannedHomePosition": list(home) if isinstance(home, tuple) else home,
                       "firmwareType": 0, "vehicleType": 12, "cruiseSpeed": 2, "hoverSpeed": 0},
           "geoFence": {"circles": [], "polygons": [], "version": 2}, "rallyPoints": {"points": [], "version": 2}}
    doc.update(top)
    return json.dumps(doc, indent=1)


def _wp(**over) -> dict:
    item = {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": 1,
            "params": [0, 0, 0, 0, 47.6001, -122.3, -5]}
    item.update(over)
    return item


def _toml(old: str, new: str) -> str:
    assert old in ETV_TOML, old
    return ETV_TOML.replace(old, new, 1)


E = "auv-sitl run: error: "

CASES: list[Case] = [
    # --- event files (paper Tables 1-2) ---
    Case("csv_not_a_number", "mission", "t,rpm,heading_deg,depth_m\n0,880,north,10\n",
         E + "{file}:2: column 'heading_deg': 'north' is not a number", "a word where a number belongs"),
    Case("csv_nan", "mission", "t,rpm,heading_deg,depth_m\n0,880,90,nan\n",
         E + "{file}:2: column 'depth_m': value nan is not finite", "NaN value"),
    Case("csv_empty", "mission", "",
         E + "{file}:1: empty file: expected a header 't,rpm,heading_deg,depth_m' or 't,rpm,rudder_deg,elevator_deg'", "empty file"),
    Case("csv_unknown_header", "mission", "t,rpm,speed\n0,880,2\n",
         E + "{file}:1: column 'speed': unknown column for a closed-loop file (expected t,rpm,heading_deg,depth_m)",
         "an unknown column"),
    Case("csv_missing_value", "mission", "t,rpm,heading_deg,depth_m\n0,880,90\n",
         E + "{file}:2: column 'depth_m': missing value", "a row with a missing cell"),
    Case("csv_negative_time", "mission", "t,rpm,heading_deg,depth_m\n0,880,90,5\n-5,880,90,5\n",
         E + "{file}:3: column 't': negative time -5", "negative event time"),
    Case("csv_first_not_zero", "mission", "t,rpm,heading_deg,depth_m\n10,880,90,5\n",
         E + "{file}:2: column 't': first event must be at t=0, got 10", "first event not at t = 0"),
    Case("csv_negative_depth", "mission", "t,rpm,heading_deg,depth_m\n0,880,90,-3\n",
         E + "{file}:2: column 'depth_m': negative depth -3", "depth above the surface"),
    Case("csv_header_only", "mission", "t,rpm,heading_deg,depth_m\n",
         E + "{file}:1: empty file: no event rows after the header", "a header and no rows"),
    Case("csv_bad_duration", "mission", "# duration_s = -4\n" + GOOD_CSV,
         E + "{file}:1: duration_s: must be > 0, got -4", "a negative `# duration_s`"),
    Case("csv_depth_1e9", "mission", "t,rpm,heading_deg,depth_m\n0,880,90,1e9\n",
         E + "{file}:2: column 'depth_m': depth 1e+09 m beyond 11000 m", "a depth of 10⁹ m"),
    Case("csv_misspelt_key", "mission", "# duraton_s = 600\n" + GOOD_CSV,
         E + "{file}:1: unknown comment key 'duraton_s' (did you mean 'duration_s'?); known: duration_s, "
         "initial_depth_m, initial_speed_m_s, initial_heading_deg (and '# check: NAME = VALUE')",
         "a misspelt `# duraton_s`"),
    Case("csv_bad_initial_depth", "mission", "# initial_depth_m = -5\n" + GOOD_CSV,
         E + "{file}:1: initial_depth_m: must be within 0..11000, got -5", "a start above the water in the file"),
    Case("csv_misspelt_check", "mission", "# check: max_rol_deg = 5\n" + GOOD_CSV,
         E + "{file}:1: unknown check 'max_rol_deg' (did you mean 'max_roll_deg'?); known: settle_s, …",
         "a misspelt `# check:`"),
    # --- QGroundControl plans ---
    Case("plan_not_json", "plan", "{\"fileType\": \"Plan\",\n  \"mission\": [\n",
         E + "{file}:3: not valid JSON: Expecting value", "truncated JSON"),
    Case("plan_wrong_filetype", "plan", json.dumps({"fileType": "Survey"}),
         E + "{file}: not a QGroundControl plan (fileType must be \"Plan\")", "not a plan"),
    Case("plan_no_items", "plan", json.dumps({"fileType": "Plan", "mission": {}}),
         E + "{file}: missing mission.items list", "no `mission.items`"),
    Case("plan_complex_item", "plan", _plan([{"type": "ComplexItem", "complexItemType": "StructureScan"}]),
         E + "{file}: mission.items[0]: 'StructureScan' items are not supported (only SimpleItem, and surveys and "
         "corridor scans with their generated items; convert other complex items to waypoints in QGroundControl)",
         "a structure scan (complex item)"),
    Case("plan_survey_without_items", "plan",
         _plan([{"type": "ComplexItem", "complexItemType": "survey", "TransectStyleComplexItem": {"Items": []}}]),
         E + "{file}: mission.items[0]: the 'survey' item has no generated items (TransectStyleComplexItem.Items): "
         "open and save the plan in QGroundControl", "a survey saved without its items"),
    Case("plan_survey_bad_item", "plan",
         _plan([{"type": "ComplexItem", "complexItemType": "survey", "TransectStyleComplexItem": {"Items": [
             _wp(), _wp(command=206, frame=2, params=[25, 0, 1, 0, 0, 0, 0])]}}]),
         E + "{file}: mission.items[0].TransectStyleComplexItem.Items[1]: command 206 unsupported …",
         "a survey that triggers a camera"),
    Case("plan_null_latitude", "plan", _plan([_wp(params=[0, 0, 0, 0, None, -122.3, -5])]),
         E + "{file}: mission.items[0]: latitude is null (a NAV_WAYPOINT needs a finite position)",
         "latitude null (QGC's NaN)"),
    Case("plan_nan_latitude", "plan", _plan([_wp(params=[0, 0, 0, 0, 47.6, -122.3, -5])]).replace("47.6,\n", "NaN,\n", 1),
         E + "{file}: mission.items[0]: latitude is null (a NAV_WAYPOINT needs a finite position)",
         "latitude `NaN`"),
    Case("plan_far_waypoint", "plan", _plan([_wp(), _wp(doJumpId=2, params=[0, 0, 0, 0, 40.0, -100.0, -5])]),
         E + "{file}: mission.items[1]: 1970 km from mission.plannedHomePosition, beyond the 100 km a mission may span",
         "a waypoint 2000 km away"),
    Case("plan_far_from_start", "plan", _plan([_wp(params=[0, 0, 0, 0, 10.0, 10.0, -5])], home=(10.0, 10.0, 0)),
         E + "{file}: item 0: 12074 km from the simulator's start (47.60000, -122.30000; --origin, --start-ned), "
         "beyond 100 km", "a plan far from the simulator's origin"),
    Case("plan_bad_home", "plan", _plan([_wp()], home=["x", -122.3, 0]),
         E + "{file}: mission.plannedHomePosition: expected [latitude, longitude, altitude] (finite numbers, degrees "
         "and m), got [\"x\", -122.3, 0]", "a malformed `plannedHomePosition`"),
    Case("plan_bad_cruise_speed", "plan", _plan([_wp()]).replace('"cruiseSpeed": 2', '"cruiseSpeed": -3'),
         E + "{file}: mission.cruiseSpeed: expected a speed in (0, 20] m/s, got -3", "a negative `cruiseSpeed`"),
    Case("plan_bad_latitude", "plan", _plan([_wp(params=[0, 0, 0, 0, 123.0, -122.3, -5])]),
         E + "{file}: mission.items[0]: latitude 123.0 out of range", "latitude 123°"),
    Case("plan_params_short", "plan", _plan([_wp(params=[0, 0, 0])]),
         E + "{file}: mission.items[0]: 'params' must be a list of 7 numbers", "3 params instead of 7"),
    Case("plan_param_text", "plan", _plan([_wp(params=[0, 0, 0, 0, 47.6, "east", -5])]),
         E + "{file}: mission.items[0].params[5]: expected a number, got 'east'", "a word in params"),
    # --- flags and parameter files: checked before anything starts ---
    Case("flag_duration_before_last_event", "mission", "t,rpm,heading_deg,depth_m\n0,880,90,5\n30,880,0,5\n",
         E + "{file}: --duration 10 must be >= the last event t=30", "`--duration` ending before the last event",
         ("--duration", "10")),
    Case("flag_start_above_water", "mission", GOOD_CSV,
         E + "--start-ned 0,0,-5: the start is 5 m above the water (down, the third value, must be >= 0)",
         "a start 5 m above the water", ("--start-ned", "0,0,-5")),
    Case("flag_current_1e9", "mission", GOOD_CSV,
         E + "environment: current 1e+09 m/s beyond 10 m/s (--current-ned, --current-profile)",
         "a current of 10⁹ m/s", ("--current-ned", "1e9,0,0")),
    Case("flag_origin_lon", "mission", GOOD_CSV,
         E + "environment: 'origin_lon_deg' 500 outside -180..180 (--origin)", "longitude 500°",
         ("--origin", "47.6,500")),
    Case("flag_param_fin_max", "mission", GOOD_CSV,
         E + "--param FIN_MAX_DEG=30 conflicts with the vehicle (etv.toml): FIN_MAX_DEG = 15, which the launcher "
         "gives the autopilot (the HIL scaling); change the vehicle file or drop FIN_MAX_DEG",
         "`--param FIN_MAX_DEG=30` against the vehicle's 15°", ("--param", "FIN_MAX_DEG=30")),
    Case("param_file_max_rpm", "param", "MAX_RPM 3000\n",
         E + "{file}: MAX_RPM 3000 conflicts with the vehicle (etv.toml): MAX_RPM = 2200, which the launcher gives "
         "the autopilot (the HIL scaling); change the vehicle file or drop MAX_RPM",
         "a parameter file's `MAX_RPM` against the vehicle's", ("--param-file", "{file}")),
    Case("flag_summary_json_bad_path", "mission", GOOD_CSV,
         E + "--summary-json {dir}/no/such/s.json: no such directory {dir}/no/such",
         "`--summary-json` into a missing directory (checked before the flight)",
         ("--summary-json", "{dir}/no/such/s.json")),
    Case("flag_start_below_seafloor", "mission", GOOD_CSV,
         E + "--start-ned 0,0,5: the start is below the seafloor at 3 m (--seafloor-m)",
         "a start below the seafloor", ("--start-ned", "0,0,5", "--seafloor-m", "3")),
    Case("flag_duration_1e12", "mission", GOOD_CSV, E + "--duration 1e+12: must be > 0 and <= 1e+07 s",
         "a mission of 10¹² s", ("--duration", "1e12")),
    Case("flag_dt_zero", "mission", GOOD_CSV, E + "--dt 0.0: must be within 0.0001..10 s", "a physics step of 0",
         ("--dt", "0")),
    Case("flag_param_misspelt", "mission", GOOD_CSV,
         E + "unknown parameter 'DEPTH_KPP' (did you mean 'DEPTH_KP'?)", "a misspelt parameter",
         ("--param", "DEPTH_KPP=1")),
    Case("flag_check_misspelt", "mission", GOOD_CSV,
         E + "unknown check 'max_rol_deg' (did you mean 'max_roll_deg'?) (known: settle_s, …", "a misspelt `--check`",
         ("--check", "max_rol_deg=3")),
    Case("flag_log_is_a_directory", "mission", GOOD_CSV, E + "--log {dir}: is a directory",
         "`--log` naming a directory", ("--log", "{dir}")),
    # --- vehicle files ---
    Case("toml_syntax", "vehicle", _toml("length_m = 1.727", "length_m = = 1.727"),
         E + "{file}: not valid TOML: Invalid value (at line 17, column 12)", "TOML syntax error"),
    Case("toml_negative_mass", "vehicle", _toml("mass_kg = 45.4", "mass_kg = -45.4"),
         E + "{file}: key 'mass.mass_kg': must be > 0, got -45.4", "negative mass"),
    Case("toml_missing_key", "vehicle", _toml("diameter_m = 0.2032", ""),
         E + "{file}: key 'hull.diameter_m': missing", "a required key missing"),
    Case("toml_wrong_type", "vehicle", _toml("length_m = 1.727", 'length_m = "long"'),
         E + "{file}: key 'hull.length_m': must be a number, got 'long'", "a string where a number belongs"),
    Case("toml_bad_matrix", "vehicle", _toml("[0.0, 8.7, 0.0],\n", ""),
         E + "{file}: key 'mass.inertia_kgm2': wrong shape 2x3, expected 3x3", "a 2×3 inertia matrix"),
    Case("toml_unknown_sensor", "vehicle", ETV_TOML + "\n[sensors.extra]\n",
         E + "{file}: key 'sensors.extra': unknown sensor key (known: accel_bias_sigma_m_s2, …",
         "an unknown `[sensors]` key"),
]


def suffix(kind: str) -> str:
    return {"mission": ".csv", "plan": ".plan", "vehicle": ".toml", "param": ".parm"}[kind]


def render_table() -> str:
    rows = ["| case | file | what is wrong | `auv-sitl run` prints (exit 2, nothing started) |",
            "|---|---|---|---|"]
    for c in CASES:
        msg = c.message.replace("{file}", f"FILE{suffix(c.kind)}").replace("{dir}", "DIR").replace("|", "\\|")
        flags = " ".join(c.flags).replace("{file}", f"FILE{suffix(c.kind)}").replace("{dir}", "DIR")
        rows.append(f"| `{c.name}` | {c.kind}{f' `{flags}`' if flags else ''} | {c.what} | `{msg}` |")
    return "\n".join(rows)


def update_doc(path: Path = DOC) -> bool:
    """Rewrite the table between the markers; True when the file changed."""
    text = path.read_text()
    new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: f"{BEGIN}\n{render_table()}\n{END}",
                 text, flags=re.S)
    if new != text:
        path.write_text(new)
    return new != text


if __name__ == "__main__":
    print("updated" if update_doc() else "up to date", DOC, file=sys.stderr)
