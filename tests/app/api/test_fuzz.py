"""Property-based fuzzing of the OpenAPI schema with schemathesis: valid and invalid requests to every
operation, generated from the schema (seeded: the hypothesis profile is derandomised); no answer is a 5xx, and
every answer passes schemathesis's checks (documented status codes, headers and bodies; invalid input
rejected) except "schema-valid input is accepted": JSON Schema cannot say that a start lies inside the map.
A second, hypothesis-driven fuzz puts what schemathesis never generates (lone surrogates, texts of up to 300 000
characters) into every text field of every body route.
"""

from __future__ import annotations

import hypothesis
import schemathesis
from hypothesis import HealthCheck, given
from hypothesis import strategies as st
from schemathesis import GenerationMode
from schemathesis.config import SchemathesisConfig

from app.api import create_app

from .conftest import idle, live_server

CASES = 600
# an invalid request may also be refused by the body cap (413) before it is parsed: a rejection too
REJECTED = [400, 401, 403, 404, 405, 406, 409, 413, 415, 422, 428, 429]
CONFIG = {
    "checks": {
        "positive_data_acceptance": {"enabled": False},
        "negative_data_rejection": {"expected-statuses": REJECTED},
    }
}


def test_fuzzing_the_openapi_schema_finds_no_server_error(settings, service):
    app = create_app(settings, service=service)
    seen: list[tuple[str, str, int]] = []
    with live_server(app) as url:
        schema = schemathesis.openapi.from_dict(app.openapi(), config=SchemathesisConfig.from_dict(CONFIG))
        cases = st.one_of(schema.as_strategy(GenerationMode.POSITIVE), schema.as_strategy(GenerationMode.NEGATIVE))

        @hypothesis.settings(max_examples=CASES, suppress_health_check=list(HealthCheck), deadline=None)
        @given(case=cases)
        def fuzz(case):
            response = case.call(base_url=url, timeout=30)
            seen.append((case.method, case.path, response.status_code))
            assert response.status_code < 500, f"{case.method} {case.path}: {response.status_code} {response.text}"
            case.validate_response(response)

        fuzz()
    idle(service)
    assert len(seen) >= 500
    assert {code // 100 for _, _, code in seen} == {2, 4}


TEXT_FIELDS = (("name",), ("method",), ("map", "rows", 0), ("robots", 0, "id"), ("map", "path"), ("map", "heightmap"))
ROUTES = (("POST", "/api/plan"), ("POST", "/api/plans"), ("POST", "/api/scenarios"), ("PUT", "/api/scenarios/{id}"))
# text schemathesis never sends: lone surrogates among other characters, and strings far past every length limit
TEXTS = st.one_of(
    st.text(st.characters(min_codepoint=0xD800, max_codepoint=0xDFFF) | st.characters(), min_size=1, max_size=40),
    st.integers(300, 300_000).map(lambda n: "x" * n),
)


def test_fuzzing_surrogates_and_oversized_texts_in_every_text_field_finds_no_server_error(client):
    import json

    from .conftest import tiny

    saved = client.post("/api/scenarios", json=tiny()).json()["id"]

    @hypothesis.settings(max_examples=150, suppress_health_check=list(HealthCheck), deadline=None)
    @given(route=st.sampled_from(ROUTES), field=st.sampled_from(TEXT_FIELDS), text=TEXTS)
    def fuzz(route, field, text):
        doc = tiny()
        if field[0] == "map" and field[1] != "rows":
            doc["map"] = {"rows": doc["map"]["rows"], field[1]: text} if field[1] == "heightmap" else {"path": text}
        else:
            target = doc
            for key in field[:-1]:
                target = target[key]
            target[field[-1]] = text
        method, path = route
        r = client.request(
            method,
            path.format(id=saved),
            content=json.dumps(doc).encode(),
            headers={"content-type": "application/json"},
        )
        assert r.status_code < 500, (route, field, r.status_code, r.text[:300])
        assert len(r.content) < 20_000  # no long echo
        r.content.decode("utf-8")

    fuzz()
    assert client.get("/api/plans").status_code == 200
    assert client.get("/api/scenarios").status_code == 200
