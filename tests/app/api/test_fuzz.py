"""Property-based fuzzing of the OpenAPI schema with schemathesis: valid and invalid requests to every
operation, generated from the schema (seeded: the hypothesis profile is derandomised); no answer is a 5xx, and
every answer passes schemathesis's checks (documented status codes, headers and bodies; invalid input
rejected) except "schema-valid input is accepted": JSON Schema cannot say that a start lies inside the map.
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
CONFIG = {"checks": {"positive_data_acceptance": {"enabled": False}}}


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
