"""Drives a running Tait server with OWSLib, a third-party OGC API client (PyPI `OWSLib`).

Usage: owslib_client.py BASE_URL CASE_JSON

Lists the processes, describes `tait-sph`, executes the case asynchronously, polls the job
until it is successful, fetches the results list and one result file, asserting on every
answer. The last line printed is `OWSLIB OK`. Run by tests/ogc_client.rs.

OWSLib's `Processes` covers the landing page, conformance, /processes, /processes/{id} and
execution; it has no job calls, so the job is polled through the same client's request helper
(`_request`: its URL building, headers, and its error on any non-2xx answer).
"""

import json
import sys
import time

from owslib.ogcapi.processes import Processes

OGC_REL = "http://www.opengis.net/def/rel/ogc/1.0/"
CONF = "http://www.opengis.net/spec/ogcapi-processes-1/1.0/conf/"


def main(base, case_path):
    with open(case_path) as f:
        case = json.load(f)

    p = Processes(base)
    rels = {link["rel"]: link["href"] for link in p.links}
    for rel in ("self", "service-desc", OGC_REL + "conformance", OGC_REL + "processes", OGC_REL + "job-list"):
        assert rel in rels, f"landing page lacks {rel}: {rels}"
    conforms = p.conformance()["conformsTo"]
    for c in ("core", "json", "job-list", "dismiss"):
        assert CONF + c in conforms, f"{c} not in {conforms}"
    print(f"landing page: {len(p.links)} links; conformance: {len(conforms)} classes")

    processes = p.processes()
    assert [q["id"] for q in processes] == ["tait-sph"], processes
    print(f"processes: {[q['id'] for q in processes]}")

    desc = p.process("tait-sph")
    assert desc["id"] == "tait-sph"
    assert desc["jobControlOptions"] == ["async-execute", "dismiss"], desc["jobControlOptions"]
    schema = desc["inputs"]["case"]["schema"]
    for k in ("name", "domain", "resolution", "physics", "run"):
        assert k in schema["properties"], f"case schema lacks {k}"
    outputs = desc["outputs"]
    assert {"summary", "final", "residuals", "case", "vtk"} <= set(outputs), outputs
    print(f"tait-sph: inputs {list(desc['inputs'])}, outputs {list(outputs)}")

    # The case as a qualified value, the encoding 18-062r2 asks for object inputs.
    status = p.execute("tait-sph", inputs={"case": {"value": case}}, async_=True)
    job_id = status["jobID"]
    assert status["status"] == "accepted", status
    assert status["processID"] == "tait-sph", status
    assert p.response_headers["Location"] == f"/jobs/{job_id}", p.response_headers
    assert p.response_headers.get("Preference-Applied") == "respond-async", p.response_headers
    print(f"executed: job {job_id} {status['status']}")

    deadline = time.time() + 120
    seen = []
    while True:
        info = p._request(path=f"jobs/{job_id}")
        assert info["jobID"] == job_id, info
        if not seen or seen[-1] != info["status"]:
            seen.append(info["status"])
        if info["status"] in ("successful", "failed", "dismissed"):
            break
        assert time.time() < deadline, f"job still {info['status']} after 120 s"
        time.sleep(0.05)
    assert info["status"] == "successful", info
    assert info["progress"] == 100, info
    print(f"job statuses seen: {' -> '.join(seen)}")

    listed = p._request(path="jobs", kwargs={"processID": "tait-sph", "status": "successful"})
    assert job_id in [j["jobID"] for j in listed["jobs"]], listed
    assert any(link["rel"] == "self" for link in listed["links"]), listed["links"]

    results_href = next(link["href"] for link in info["links"] if link["rel"] == OGC_REL + "results")
    assert results_href == f"/jobs/{job_id}/results", results_href
    results = p._request(path=results_href.lstrip("/"))
    names = [f["name"] for f in results["files"]]
    for name in ("summary.json", "final.json", "residuals.csv", "case.json"):
        assert name in names, f"{name} not in {names}"
    print(f"results: {len(names)} files")

    summary = p._request(path=f"jobs/{job_id}/results/summary.json")
    assert summary["case"] == case["name"], summary
    assert summary["status"] == "converged", summary
    # The shipped plate scores 0.0043 °C RMS against the series solution (README); 0.01 °C
    # leaves room for platform rounding and still catches a wrong answer.
    rms = summary["errors"]["rms_T"]
    assert rms < 0.01, f"RMS error {rms} °C"
    print(f"summary.json: {summary['status']}, RMS error {rms:.4g} °C")
    print("OWSLIB OK")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
