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
