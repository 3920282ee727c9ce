"""A client that is not ours talks to a running coordinator.

Uses only grpcio, grpcio-reflection and grpcio-health-checking from PyPI:
no toda-generated code. It lists the services through server reflection,
checks grpc.health.v1 reports SERVING, builds the toda.v1 messages from the
descriptors the server sends, submits an experiment and reads it back, and
checks that an unknown experiment gives NOT_FOUND.

    coordinator_reflection_check.py HOST:PORT
"""
import sys

import grpc
from google.protobuf import descriptor_pool, message_factory
from grpc_health.v1 import health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc
from grpc_reflection.v1alpha.proto_reflection_descriptor_database import (
    ProtoReflectionDescriptorDatabase,
)

CONFIG = """name: from-python
seed: 11
stages: [targetmix, evaluate]
service: {trainers: 1, augmenters: 0}
"""


def message_class(pool, full_name):
    descriptor = pool.FindMessageTypeByName(full_name)
    if hasattr(message_factory, "GetMessageClass"):
        return message_factory.GetMessageClass(descriptor)
    return message_factory.MessageFactory(pool).GetPrototype(descriptor)


def unary(channel, pool, method, request_type, response_type):
    request_class = message_class(pool, request_type)
    response_class = message_class(pool, response_type)
    call = channel.unary_unary(
        method,
        request_serializer=lambda m: m.SerializeToString(),
        response_deserializer=response_class.FromString,
    )
    return request_class, call


def main():
    target = sys.argv[1]
    channel = grpc.insecure_channel(target)
    grpc.channel_ready_future(channel).result(timeout=10)

    # 1. Reflection lists the services.
    stub = reflection_pb2_grpc.ServerReflectionStub(channel)
    responses = stub.ServerReflectionInfo(iter([reflection_pb2.ServerReflectionRequest(list_services="")]))
    services = sorted(s.name for r in responses for s in r.list_services_response.service)
    print("services:", ", ".join(services))
    for name in ("toda.v1.Experiments", "toda.v1.Workers", "grpc.health.v1.Health"):
        assert name in services, f"{name} not listed: {services}"

    # 2. Health says SERVING (the server as a whole, service "").
    health = health_pb2_grpc.HealthStub(channel)
    for service in ("", "toda.v1.Experiments", "toda.v1.Workers"):
        status = health.Check(health_pb2.HealthCheckRequest(service=service), timeout=5).status
        assert status == health_pb2.HealthCheckResponse.SERVING, (service, status)
    print("health: SERVING")

    # 3. Messages built from the server's own descriptors.
    pool = descriptor_pool.DescriptorPool(ProtoReflectionDescriptorDatabase(channel))
    experiments = pool.FindServiceByName("toda.v1.Experiments")
    assert "SubmitExperiment" in [m.name for m in experiments.methods]
    state_enum = pool.FindEnumTypeByName("toda.v1.ExperimentState")
    queued = state_enum.values_by_name["EXPERIMENT_STATE_QUEUED"].number

    Submit, submit = unary(channel, pool, "/toda.v1.Experiments/SubmitExperiment",
                           "toda.v1.SubmitExperimentRequest", "toda.v1.SubmitExperimentResponse")
    response = submit(Submit(config_yaml=CONFIG, overrides=["seed=12"], idempotency_key="python-check"),
                      timeout=10)
    experiment = response.experiment
    assert experiment.id.startswith("exp-"), experiment.id
    assert experiment.name == "from-python", experiment.name
    assert experiment.state == queued, experiment.state
    assert [p.stage for p in experiment.plan] == [1, 4], list(experiment.plan)
    print("submitted:", experiment.id, state_enum.values_by_number[experiment.state].name)

    Get, get = unary(channel, pool, "/toda.v1.Experiments/GetExperiment",
                     "toda.v1.GetExperimentRequest", "toda.v1.Experiment")
    again = get(Get(id=experiment.id), timeout=10)
    assert again.id == experiment.id
    assert "seed: 12" in again.config_yaml, again.config_yaml

    try:
        get(Get(id="exp-424242"), timeout=10)
        raise AssertionError("an unknown experiment was found")
    except grpc.RpcError as e:
        assert e.code() == grpc.StatusCode.NOT_FOUND, e.code()
    try:
        submit(Submit(config_yaml="stages: [targetmix\n"), timeout=10)
        raise AssertionError("a malformed config was accepted")
    except grpc.RpcError as e:
        assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, e.code()
        assert "config" in e.details(), e.details()
    print("errors: NOT_FOUND and INVALID_ARGUMENT as documented")
    print("coordinator reflection check passed")


if __name__ == "__main__":
    main()
