#!/usr/bin/env python3
"""Runs the grading image as Gradescope and PrairieLearn run it, against sample
submissions of the example course laid out as each platform lays them out, and checks
every results file field by field (called by scripts/grader-check.sh, which builds the
image; docs/PLATFORMS.md is the specification checked).

    scripts/grader_check.py --image IMAGE --bin PULSO --course examples/course --work DIR
                            [--label KEY=VALUE] [--podman podman]

For every case: the container exits 0 and writes results/results.json; the file has
exactly the members the platform mode writes, with the values expected from the
assignment file (read here with tomllib: the test names, points and totals) and from the
case (which tests fail, what the feedback says); the host binary run on a copy of the
same layout writes the identical file; and `pulso assignment grade` gives the same points
field by field. Prints one line per check; exits 1 on the first failure.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tomllib

RIGHT = "s01.garcia@uni.example"  # the key's answers, full precision
PARTIAL = "s05.lopez@uni.example"  # q1 without a z^-1: that one field wrong
GARBAGE = "s19.diaz@uni.example"  # answers.json that is not JSON
PARTIAL_FAILS = {"q1 /system": "z^-1"}  # failing test -> a word its feedback must contain


def fail(msg):
    print(f"[grader-check] FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def ok(msg):
    print(f"[grader-check] ok: {msg}")


def expect(cond, msg):
    if not cond:
        fail(msg)


class Course:
    """The assignment as the checks need it: problems, asked pointers (sorted, as the core
    grades them), points."""

    def __init__(self, path):
        with open(path, "rb") as f:
            a = tomllib.load(f)
        self.id = a["id"]
        self.problems = []
        for p in a["problem"]:
            asked = sorted(((k if k.startswith("/") else "/" + k), float(v)) for k, v in p["ask"].items())
            self.problems.append((p["id"], p.get("title"), asked))
        self.max = sum(v for _, _, asked in self.problems for _, v in asked)

    def tests(self, only=None):
        """(name, number, points, problem title) per asked field, in order (of the problems
        in `only`, when given)."""
        out = []
        for i, (pid, title, asked) in enumerate(self.problems):
            if only is not None and pid not in only:
                continue
            for j, (ptr, pts) in enumerate(asked):
                out.append((f"{pid} {ptr}", f"{i + 1}.{j + 1}", pts, title))
        return out


def submission_of(course_dir, student):
    for ext in ("json", "toml"):
        p = os.path.join(course_dir, "submissions", f"{student}.{ext}")
        if os.path.exists(p):
            return p
    fail(f"no submission of {student} under {course_dir}/submissions")


def run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    return r.returncode, r.stdout, r.stderr


def podman_run(args, image, label, mounts, argv, entrypoint=None):
    cmd = [args.podman, "run", "--rm", "--network", "none", "--pull=never", "--label", label]
    for src, dst, mode in mounts:
        cmd += ["-v", f"{src}:{dst}" + (f":{mode}" if mode else "")]
    if entrypoint:
        cmd += ["--entrypoint", entrypoint]
    cmd += [image] + argv
    rc, out, err = run(cmd)
    err = "\n".join(l for l in err.splitlines() if "unable to get systemd connection" not in l)
    return rc, out, err


def load(path):
    expect(os.path.isfile(path), f"{path} was not written")
    with open(path, encoding="utf-8") as f:
        text = f.read()
    try:
        return json.loads(text)
    except ValueError as e:
        fail(f"{path} is not JSON: {e}")


def grade_points(args, assignment, sub_path):
    """{test name: points} from `pulso assignment grade --format json`."""
    rc, out, err = run([args.bin, "assignment", "grade", assignment, sub_path, "--format", "json"])
    expect(rc == 0, f"pulso assignment grade {sub_path}: exit {rc}: {err}")
    try:
        v = json.loads(out)
    except ValueError:
        v = [json.loads(l) for l in out.splitlines() if l.strip()]
    results = v if isinstance(v, list) else v.get("results", [v])
    expect(len(results) == 1, f"grade gave {len(results)} results for one submission")
    pts = {}
    for p in results[0]["problems"]:
        for f in p["fields"]:
            pts[f"{p['id']} {f['field']}"] = f["points"]
    return pts


# ---------------------------------------------------------------------------------------
# Gradescope

GS_KEYS = {"score", "output", "output_format", "test_output_format", "test_name_format",
           "visibility", "tests", "extra_data"}
GS_KEYS_UNREADABLE = GS_KEYS - {"extra_data"}
GS_TEST_KEYS = {"name", "number", "score", "max_score", "status", "output", "visibility"}


def gs_layout(base, course_dir, assignment_text, student, answers_src, answers_name="answers.json"):
    os.makedirs(os.path.join(base, "source"))
    os.makedirs(os.path.join(base, "submission"))
    os.makedirs(os.path.join(base, "results"))
    with open(os.path.join(base, "source", "assignment.toml"), "w", encoding="utf-8") as f:
        f.write(assignment_text)
    if answers_src is not None:
        shutil.copyfile(answers_src, os.path.join(base, "submission", answers_name))
    meta = {
        "id": 123456,
        "created_at": "2026-12-18T10:00:00.000000-08:00",
        "assignment": {"id": 25828, "course_id": 1234, "title": "Homework 3", "total_points": "22.0",
                       "group_submission": False, "group_size": None},
        "submission_method": "upload",
        "users": [{"email": student, "id": 1, "name": student.split("@")[0]}],
        "previous_submissions": [],
    }
    with open(os.path.join(base, "submission_metadata.json"), "w", encoding="utf-8") as f:
        json.dump(meta, f)


def gs_run(args, base):
    mounts = [
        (os.path.join(base, "source"), "/autograder/source", "ro"),
        (os.path.join(base, "submission"), "/autograder/submission", "ro"),
        (os.path.join(base, "submission_metadata.json"), "/autograder/submission_metadata.json", "ro"),
        (os.path.join(base, "results"), "/autograder/results", None),
    ]
    return podman_run(args, args.image, args.label, mounts, ["/autograder/run_autograder"])


def gs_host(args, base, copy):
    shutil.copytree(base, copy)
    os.remove(os.path.join(copy, "results", "results.json"))
    rc, _, err = run([args.bin, "assignment", "gradescope", "--assignment",
                      os.path.join(copy, "source", "assignment.toml"), "--root", copy])
    expect(rc == 0, f"host pulso assignment gradescope: exit {rc}: {err}")
    return load(os.path.join(copy, "results", "results.json"))


def gs_check_graded(course, r, student, fails, case):
    expect(set(r) == GS_KEYS, f"gradescope {case}: members {sorted(r)} != {sorted(GS_KEYS)}")
    for k in ("output_format", "test_output_format", "test_name_format"):
        expect(r[k] == "text", f"gradescope {case}: {k} = {r[k]!r}, not 'text'")
    expect(r["visibility"] == "visible", f"gradescope {case}: visibility {r['visibility']!r}")
    expect(r["extra_data"] == {"assignment": course.id, "student": student},
           f"gradescope {case}: extra_data {r['extra_data']}")
    want = course.tests()
    expect(len(r["tests"]) == len(want), f"gradescope {case}: {len(r['tests'])} tests, want {len(want)}")
    earned = 0.0
    for t, (name, number, pts, _) in zip(r["tests"], want):
        expect(set(t) == GS_TEST_KEYS, f"gradescope {case}: test members {sorted(t)}")
        expect(t["name"] == name and t["number"] == number,
               f"gradescope {case}: test {t['name']!r} #{t['number']}, want {name!r} #{number}")
        expect(t["max_score"] == pts, f"gradescope {case}: {name} max_score {t['max_score']} != {pts}")
        expect(t["visibility"] == "visible", f"gradescope {case}: {name} visibility")
        expect(isinstance(t["output"], str) and t["output"], f"gradescope {case}: {name} has no feedback")
        if name in fails:
            expect(t["status"] == "failed" and t["score"] == 0,
                   f"gradescope {case}: {name} should fail with 0: {t}")
            expect(fails[name] in t["output"], f"gradescope {case}: {name} feedback lacks {fails[name]!r}: {t['output']!r}")
        else:
            expect(t["status"] == "passed" and t["score"] == pts,
                   f"gradescope {case}: {name} should pass with {pts}: {t}")
        earned += t["score"]
    want_score = course.max - sum(p for n, _, p, _ in want if n in fails)
    expect(abs(r["score"] - want_score) < 1e-9 and abs(earned - want_score) < 1e-9,
           f"gradescope {case}: score {r['score']} (tests {earned}), want {want_score}")
    first = r["output"].splitlines()[0]
    expect(first == f"{course.id}: {pts_text(want_score)} of {pts_text(course.max)} points (student {student}).",
           f"gradescope {case}: output starts {first!r}")
    ok(f"gradescope {case}: score {r['score']} of {course.max}, {len(r['tests'])} tests, "
       f"failed {sorted(fails) or 'none'}")


def pts_text(x):
    if float(x).is_integer():
        return str(int(x))
    return f"{x:.3f}".rstrip("0").rstrip(".")


def gs_check_unreadable(course, r, reason, case):
    expect(set(r) == GS_KEYS_UNREADABLE, f"gradescope {case}: members {sorted(r)}")
    expect(r["score"] == 0, f"gradescope {case}: score {r['score']}")
    expect("could not be graded" in r["output"] and reason in r["output"],
           f"gradescope {case}: output lacks the reason {reason!r}: {r['output']!r}")
    want = course.tests()
    expect([t["name"] for t in r["tests"]] == [n for n, _, _, _ in want], f"gradescope {case}: test names")
    for t, (_, number, pts, _) in zip(r["tests"], want):
        expect(t["score"] == 0 and t["max_score"] == pts and t["status"] == "failed" and t["number"] == number,
               f"gradescope {case}: {t}")
    ok(f"gradescope {case}: score 0, output says {reason!r}, {len(r['tests'])} failed tests of 0")


def gradescope(args, course, assignment, work):
    text = open(assignment, encoding="utf-8").read()
    cases = [
        ("right", RIGHT, submission_of(args.course, RIGHT), {}),
        ("partial", PARTIAL, submission_of(args.course, PARTIAL), PARTIAL_FAILS),
        ("garbage", GARBAGE, submission_of(args.course, GARBAGE), None),
    ]
    for case, student, sub, fails in cases:
        base = os.path.join(work, f"gs-{case}")
        name = "answers." + sub.rsplit(".", 1)[1]
        gs_layout(base, args.course, text, student, sub, name)
        rc, _, err = gs_run(args, base)
        expect(rc == 0, f"gradescope {case}: run_autograder exit {rc}: {err}")
        r = load(os.path.join(base, "results", "results.json"))
        if fails is None:
            gs_check_unreadable(course, r, "not valid JSON", case)
        else:
            gs_check_graded(course, r, student, fails, case)
            pts = grade_points(args, assignment, sub)
            expect(pts == {t["name"]: t["score"] for t in r["tests"]},
                   f"gradescope {case}: points differ from pulso assignment grade: {pts}")
            ok(f"gradescope {case}: the same points as pulso assignment grade, field by field")
        host = gs_host(args, base, base + "-host")
        expect(host == r, f"gradescope {case}: the host binary wrote a different results.json")
        ok(f"gradescope {case}: the host binary writes the identical results.json")

    # the teacher's error: an assignment that does not validate
    base = os.path.join(work, "gs-misconfigured")
    gs_layout(base, args.course, text.replace('op = "margins"', 'op = "margin"'), RIGHT,
              submission_of(args.course, RIGHT))
    rc, _, err = gs_run(args, base)
    expect(rc == 0, f"gradescope misconfigured: exit {rc}: {err}")
    r = load(os.path.join(base, "results", "results.json"))
    expect(set(r) == {"score", "output", "output_format", "visibility", "tests"}, f"gradescope misconfigured: {sorted(r)}")
    expect(r["score"] == 0 and r["tests"] == [] and "misconfigured" in r["output"] and "margin" in r["output"],
           f"gradescope misconfigured: {r}")
    ok("gradescope misconfigured assignment: score 0, no tests, output names the bad op")


# ---------------------------------------------------------------------------------------
# PrairieLearn

PL_KEYS = {"gradable", "score", "message", "output", "tests"}
PL_TEST_KEYS = {"name", "description", "points", "max_points", "message", "output"}


def is_system(v):
    return isinstance(v, dict) and any(k in v for k in ("num", "expr", "zeros", "poles"))


def flat_answers(answers):
    """{"q1.system": "<JSON text>", "q5.info.overshoot": 16.3}: PrairieLearn answer names as
    a class CSV's columns are written; systems as JSON text (read as a CSV cell is)."""
    out = {}

    def walk(prefix, v):
        if isinstance(v, dict) and not is_system(v):
            for k, x in v.items():
                walk(f"{prefix}.{k}", x)
        elif is_system(v):
            out[prefix] = json.dumps(v)
        else:
            out[prefix] = v

    for pid, a in answers.items():
        walk(pid, a)
    return out


def key_of(args, assignment, student):
    rc, out, err = run([args.bin, "assignment", "key", assignment, "--student", student, "--format", "json"])
    expect(rc == 0, f"pulso assignment key: exit {rc}: {err}")
    return json.loads(out)


def variables_of(args, assignment, student):
    rc, out, err = run([args.bin, "assignment", "sheet", assignment, "--student", student, "--format", "json"])
    expect(rc == 0, f"pulso assignment sheet: exit {rc}: {err}")
    return {p["id"]: p["variables"] for p in json.loads(out)["problems"]}


def pl_layout(base, assignment_text, data, student_file=None):
    for d in ("data", "student", "tests"):
        os.makedirs(os.path.join(base, d))
    with open(os.path.join(base, "tests", "assignment.toml"), "w", encoding="utf-8") as f:
        f.write(assignment_text)
    with open(os.path.join(base, "data", "data.json"), "w", encoding="utf-8") as f:
        json.dump(data, f)
    if student_file:
        shutil.copyfile(student_file, os.path.join(base, "student", "answers.json"))


def pl_run(args, base, extra=()):
    if extra:
        # as PrairieLearn runs an info.json entrypoint with arguments
        return podman_run(args, args.image, args.label, [(base, "/grade", None)],
                          ["prairielearn", *extra], entrypoint="/usr/local/bin/pulso-grade")
    return podman_run(args, args.image, args.label, [(base, "/grade", None)], ["prairielearn"])


def pl_host(args, base, copy, extra=()):
    shutil.copytree(base, copy)
    shutil.rmtree(os.path.join(copy, "results"))
    rc, _, err = run([args.bin, "assignment", "prairielearn", "--assignment",
                      os.path.join(copy, "tests", "assignment.toml"), "--root", copy, *extra])
    expect(rc == 0, f"host pulso assignment prairielearn: exit {rc}: {err}")
    return load(os.path.join(copy, "results", "results.json"))


def pl_data(submitted, params):
    return {"params": params, "correct_answers": {}, "submitted_answers": submitted,
            "format_errors": {}, "partial_scores": {}, "score": 0, "feedback": {},
            "variant_seed": 1234567, "options": {}, "raw_submitted_answers": submitted}


def pl_check_graded(course, r, fails, case, only=None):
    expect(set(r) == PL_KEYS, f"prairielearn {case}: members {sorted(r)} != {sorted(PL_KEYS)}")
    expect(r["gradable"] is True, f"prairielearn {case}: gradable {r['gradable']}")
    want = course.tests(only)
    expect(len(r["tests"]) == len(want), f"prairielearn {case}: {len(r['tests'])} tests")
    earned = 0.0
    for t, (name, _, pts, title) in zip(r["tests"], want):
        keys = PL_TEST_KEYS if title else PL_TEST_KEYS - {"description"}
        expect(set(t) == keys, f"prairielearn {case}: test members {sorted(t)}")
        expect(t["name"] == name, f"prairielearn {case}: test {t['name']!r}, want {name!r}")
        expect(t.get("description") == title, f"prairielearn {case}: {name} description {t.get('description')!r}")
        expect(t["max_points"] == pts, f"prairielearn {case}: {name} max_points {t['max_points']}")
        if name in fails:
            expect(t["points"] == 0 and t["output"] == "verdict: incorrect",
                   f"prairielearn {case}: {name} should be incorrect with 0: {t}")
            expect(fails[name] in t["message"], f"prairielearn {case}: {name} message lacks {fails[name]!r}")
        else:
            expect(t["points"] == pts and t["output"] == "verdict: correct",
                   f"prairielearn {case}: {name} should be correct with {pts}: {t}")
        earned += t["points"]
    total = sum(p for _, _, p, _ in want)
    want_pts = total - sum(p for n, _, p, _ in want if n in fails)
    expect(abs(earned - want_pts) < 1e-9, f"prairielearn {case}: points {earned}, want {want_pts}")
    expect(abs(r["score"] - want_pts / total) < 1e-12 and 0 <= r["score"] <= 1,
           f"prairielearn {case}: score {r['score']}, want {want_pts / total}")
    expect(r["message"] == f"{pts_text(want_pts)} of {pts_text(total)} points.",
           f"prairielearn {case}: message {r['message']!r}")
    ok(f"prairielearn {case}: gradable, score {r['score']:.4f} = {pts_text(want_pts)}/{pts_text(total)}, "
       f"tests {len(want)}, failed {sorted(fails) or 'none'}")


def prairielearn(args, course, assignment, work):
    text = open(assignment, encoding="utf-8").read()
    right = key_of(args, assignment, RIGHT)["answers"]
    right_vars = variables_of(args, assignment, RIGHT)
    with open(submission_of(args.course, PARTIAL), encoding="utf-8") as f:
        partial = json.load(f)["answers"]
    partial_vars = variables_of(args, assignment, PARTIAL)
    q4 = {k: v for k, v in flat_answers({"q4": right["q4"]}).items()}
    cases = [
        # flat answer names, params per problem id, no student: only params give the numbers
        ("right", pl_data(flat_answers(right), right_vars), None, {}, ()),
        # nested answers, per-problem params
        ("partial", pl_data(partial, partial_vars), None, PARTIAL_FAILS, ()),
        # nothing submitted but a file that is not JSON
        ("garbage", pl_data({}, right_vars), submission_of(args.course, GARBAGE), None, ()),
        # a question on q4 only: flat params (with a member of the question's own), flat answers
        ("one-problem", pl_data(q4, {**right_vars["q4"], "html": "<p>q4</p>"}), None, {}, ("--problem", "q4")),
    ]
    for case, data, student_file, fails, extra in cases:
        base = os.path.join(work, f"pl-{case}")
        pl_layout(base, text, data, student_file)
        rc, _, err = pl_run(args, base, extra)
        expect(rc == 0, f"prairielearn {case}: exit {rc}: {err}")
        r = load(os.path.join(base, "results", "results.json"))
        if fails is None:
            expect(set(r) == {"gradable", "message", "format_errors"}, f"prairielearn {case}: members {sorted(r)}")
            expect(r["gradable"] is False, f"prairielearn {case}: gradable {r['gradable']}")
            expect("could not be graded" in r["message"] and "not valid JSON" in r["message"],
                   f"prairielearn {case}: message {r['message']!r}")
            expect(r["format_errors"] == [r["message"]], f"prairielearn {case}: format_errors {r['format_errors']}")
            ok(f"prairielearn {case}: gradable false, message says {r['message'][:70]!r}...")
        else:
            pl_check_graded(course, r, fails, case, only={"q4"} if extra else None)
        host = pl_host(args, base, base + "-host", extra)
        expect(host == r, f"prairielearn {case}: the host binary wrote a different results.json")
        ok(f"prairielearn {case}: the host binary writes the identical results.json")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--image", required=True)
    ap.add_argument("--bin", required=True)
    ap.add_argument("--course", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--label", default="pulso-grader-check=1")
    ap.add_argument("--podman", default="podman")
    args = ap.parse_args()
    assignment = os.path.join(args.course, "assignment.toml")
    course = Course(assignment)
    os.makedirs(args.work, exist_ok=True)
    gradescope(args, course, assignment, args.work)
    prairielearn(args, course, assignment, args.work)
    print("[grader-check] every results file checked")


if __name__ == "__main__":
    main()
