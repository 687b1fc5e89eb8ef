"""Property-based requests generated from the service's OpenAPI schema (schemathesis,
bounded examples) against a real server: whatever arrives, the answer is never a 5xx
and always matches the documented content type."""

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import content_type_conformance

from api.app import create_app
from api.settings import Settings
from api.background import serving

pytestmark = pytest.mark.slow
schema = schemathesis.openapi.from_dict(create_app(Settings()).openapi())


@pytest.fixture(scope="module")
def live(tmp_path_factory, anny_body):
    with serving(Settings(store=tmp_path_factory.mktemp("store"), enrol_iterations=5)) as url:
        yield url


@schema.parametrize()
@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
def test_generated_requests_never_crash_the_server(case, live):
    case.call_and_validate(base_url=live, checks=[not_a_server_error, content_type_conformance], timeout=60)


def test_stateful_call_sequences_never_crash_the_server(live):
    """Sequences along the links schemathesis infers (an enrolment's id into GET and
    DELETE /identities/{id}), bounded in examples and steps."""
    calls = []

    class Workflow(schema.as_state_machine()):
        def get_call_kwargs(self, case):
            return {"base_url": live, "timeout": 60}

        def validate_response(self, response, case, **kwargs):
            calls.append((case.operation.label, response.status_code))
            case.validate_response(response, checks=[not_a_server_error, content_type_conformance])

    Workflow.run(settings=settings(max_examples=10, stateful_step_count=4, deadline=None,
                                   suppress_health_check=list(HealthCheck), derandomize=True))
    assert len(calls) >= 10, calls  # the machine did run sequences
