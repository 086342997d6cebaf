"""Units and scale against the robot, and data the model does not use (issue 16): the refusal cases.

Each case is run from the command line by ``tests/test_limits_units.py``; the docs' "Limits and
safety" table is generated from this list. ``outcome``: ``refused`` (bad input, exit 2, nothing
written), ``warned`` (accepted, the warning names the problem) or ``untrusted`` (exit 1: a result
that must not be trusted; written only with ``--accept-implausible``, marked implausible).
"""

CASES: list[dict] = [
    {
        "id": "points-metres-declared-mm",
        "input": "A ur5e point file in metres under `# units: length=mm`.",
        "outcome": "refused",
        "exit": 2,
        "message": "the data look like metres, not millimetres; declare `# units: length=m` or pass --length-unit m",
    },
    {
        "id": "ball-bar-0.3-mm",
        "input": "A ball-bar file of a 0.3 m bar under `# units: length=mm` (the bar reads 0.3 mm).",
        "outcome": "refused",
        "exit": 2,
        "message": "the bar lengths measure",
    },
    {
        "id": "points-centimetres-declared-mm",
        "input": "A ur5e point file in centimetres under `# units: length=mm` (10 times small: the links shrink by 90 %).",
        "outcome": "untrusted",
        "exit": 1,
        "message": "implausible calibration",
    },
    {
        "id": "points-centimetres-accepted",
        "input": "The same with --accept-implausible: written, status implausible in result.json and the report.",
        "outcome": "untrusted",
        "exit": 1,
        "message": "accepted although implausible",
    },
    {
        "id": "mimic-column-moves-alone",
        "input": "A column for joint j3, a mimic of j2 in the model, measured on an arm whose j3 moves on its own.",
        "outcome": "untrusted",
        "exit": 1,
        "message": "the model does not fit these data",
    },
    {
        "id": "mimic-column-follows",
        "input": "A column for joint j3, a mimic of j2 in the model, whose values follow j2 as the model says.",
        "outcome": "warned",
        "exit": 0,
        "message": "column 'j3' is not used",
    },
    {
        "id": "mimic-numbered-columns",
        "input": "Joint columns q1 .. q4 for a chain of 3 joints of its own and a mimic follower.",
        "outcome": "refused",
        "exit": 2,
        "message": "would be read shifted",
    },
]
