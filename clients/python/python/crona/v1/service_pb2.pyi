from crona.v1 import env_pb2 as _env_pb2
from crona.v1 import error_pb2 as _error_pb2
from crona.v1 import tensor_pb2 as _tensor_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class PolicyMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    POLICY_MODE_UNSPECIFIED: _ClassVar[PolicyMode]
    POLICY_MODE_DETERMINISTIC: _ClassVar[PolicyMode]
    POLICY_MODE_SAMPLED: _ClassVar[PolicyMode]
POLICY_MODE_UNSPECIFIED: PolicyMode
POLICY_MODE_DETERMINISTIC: PolicyMode
POLICY_MODE_SAMPLED: PolicyMode

class InfoRequest(_message.Message):
    __slots__ = ("schema_version",)
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    def __init__(self, schema_version: _Optional[int] = ...) -> None: ...

class SceneInfo(_message.Message):
    __slots__ = ("name", "scene_hash", "nodes", "horizon", "train_episodes", "val_episodes")
    NAME_FIELD_NUMBER: _ClassVar[int]
    SCENE_HASH_FIELD_NUMBER: _ClassVar[int]
    NODES_FIELD_NUMBER: _ClassVar[int]
    HORIZON_FIELD_NUMBER: _ClassVar[int]
    TRAIN_EPISODES_FIELD_NUMBER: _ClassVar[int]
    VAL_EPISODES_FIELD_NUMBER: _ClassVar[int]
    name: str
    scene_hash: str
    nodes: int
    horizon: int
    train_episodes: int
    val_episodes: int
    def __init__(self, name: _Optional[str] = ..., scene_hash: _Optional[str] = ..., nodes: _Optional[int] = ..., horizon: _Optional[int] = ..., train_episodes: _Optional[int] = ..., val_episodes: _Optional[int] = ...) -> None: ...

class TeamInfo(_message.Message):
    __slots__ = ("name", "agent_sensors")
    NAME_FIELD_NUMBER: _ClassVar[int]
    AGENT_SENSORS_FIELD_NUMBER: _ClassVar[int]
    name: str
    agent_sensors: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, name: _Optional[str] = ..., agent_sensors: _Optional[_Iterable[str]] = ...) -> None: ...

class Limits(_message.Message):
    __slots__ = ("max_sessions", "max_envs_per_session", "max_total_envs", "max_payload_bytes", "max_reply_bytes")
    MAX_SESSIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_ENVS_PER_SESSION_FIELD_NUMBER: _ClassVar[int]
    MAX_TOTAL_ENVS_FIELD_NUMBER: _ClassVar[int]
    MAX_PAYLOAD_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_REPLY_BYTES_FIELD_NUMBER: _ClassVar[int]
    max_sessions: int
    max_envs_per_session: int
    max_total_envs: int
    max_payload_bytes: int
    max_reply_bytes: int
    def __init__(self, max_sessions: _Optional[int] = ..., max_envs_per_session: _Optional[int] = ..., max_total_envs: _Optional[int] = ..., max_payload_bytes: _Optional[int] = ..., max_reply_bytes: _Optional[int] = ...) -> None: ...

class ServerInfo(_message.Message):
    __slots__ = ("server_id", "crona_version", "schema_versions", "scenes", "teams", "sensors", "limits", "sessions", "envs")
    SERVER_ID_FIELD_NUMBER: _ClassVar[int]
    CRONA_VERSION_FIELD_NUMBER: _ClassVar[int]
    SCHEMA_VERSIONS_FIELD_NUMBER: _ClassVar[int]
    SCENES_FIELD_NUMBER: _ClassVar[int]
    TEAMS_FIELD_NUMBER: _ClassVar[int]
    SENSORS_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    SESSIONS_FIELD_NUMBER: _ClassVar[int]
    ENVS_FIELD_NUMBER: _ClassVar[int]
    server_id: str
    crona_version: str
    schema_versions: _containers.RepeatedScalarFieldContainer[int]
    scenes: _containers.RepeatedCompositeFieldContainer[SceneInfo]
    teams: _containers.RepeatedCompositeFieldContainer[TeamInfo]
    sensors: _containers.RepeatedScalarFieldContainer[str]
    limits: Limits
    sessions: int
    envs: int
    def __init__(self, server_id: _Optional[str] = ..., crona_version: _Optional[str] = ..., schema_versions: _Optional[_Iterable[int]] = ..., scenes: _Optional[_Iterable[_Union[SceneInfo, _Mapping]]] = ..., teams: _Optional[_Iterable[_Union[TeamInfo, _Mapping]]] = ..., sensors: _Optional[_Iterable[str]] = ..., limits: _Optional[_Union[Limits, _Mapping]] = ..., sessions: _Optional[int] = ..., envs: _Optional[int] = ...) -> None: ...

class InfoReply(_message.Message):
    __slots__ = ("info", "error")
    INFO_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    info: ServerInfo
    error: _error_pb2.Error
    def __init__(self, info: _Optional[_Union[ServerInfo, _Mapping]] = ..., error: _Optional[_Union[_error_pb2.Error, _Mapping]] = ...) -> None: ...

class MakeRequest(_message.Message):
    __slots__ = ("schema_version", "client_id", "config", "eval", "compact_batches")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    CONFIG_FIELD_NUMBER: _ClassVar[int]
    EVAL_FIELD_NUMBER: _ClassVar[int]
    COMPACT_BATCHES_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    client_id: str
    config: _env_pb2.EnvConfig
    eval: EvalRequest
    compact_batches: bool
    def __init__(self, schema_version: _Optional[int] = ..., client_id: _Optional[str] = ..., config: _Optional[_Union[_env_pb2.EnvConfig, _Mapping]] = ..., eval: _Optional[_Union[EvalRequest, _Mapping]] = ..., compact_batches: _Optional[bool] = ...) -> None: ...

class EvalRequest(_message.Message):
    __slots__ = ("method", "training_seed", "policy_mode", "checkpoint", "checkpoint_hash", "config_json", "source")
    METHOD_FIELD_NUMBER: _ClassVar[int]
    TRAINING_SEED_FIELD_NUMBER: _ClassVar[int]
    POLICY_MODE_FIELD_NUMBER: _ClassVar[int]
    CHECKPOINT_FIELD_NUMBER: _ClassVar[int]
    CHECKPOINT_HASH_FIELD_NUMBER: _ClassVar[int]
    CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    method: str
    training_seed: int
    policy_mode: PolicyMode
    checkpoint: str
    checkpoint_hash: str
    config_json: str
    source: str
    def __init__(self, method: _Optional[str] = ..., training_seed: _Optional[int] = ..., policy_mode: _Optional[_Union[PolicyMode, str]] = ..., checkpoint: _Optional[str] = ..., checkpoint_hash: _Optional[str] = ..., config_json: _Optional[str] = ..., source: _Optional[str] = ...) -> None: ...

class EvalPlan(_message.Message):
    __slots__ = ("protocol_version", "episode_set", "episode_ids")
    PROTOCOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    EPISODE_SET_FIELD_NUMBER: _ClassVar[int]
    EPISODE_IDS_FIELD_NUMBER: _ClassVar[int]
    protocol_version: int
    episode_set: str
    episode_ids: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, protocol_version: _Optional[int] = ..., episode_set: _Optional[str] = ..., episode_ids: _Optional[_Iterable[int]] = ...) -> None: ...

class Session(_message.Message):
    __slots__ = ("server_id", "session_id", "token", "spec", "eval")
    SERVER_ID_FIELD_NUMBER: _ClassVar[int]
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    TOKEN_FIELD_NUMBER: _ClassVar[int]
    SPEC_FIELD_NUMBER: _ClassVar[int]
    EVAL_FIELD_NUMBER: _ClassVar[int]
    server_id: str
    session_id: str
    token: str
    spec: _env_pb2.EnvSpec
    eval: EvalPlan
    def __init__(self, server_id: _Optional[str] = ..., session_id: _Optional[str] = ..., token: _Optional[str] = ..., spec: _Optional[_Union[_env_pb2.EnvSpec, _Mapping]] = ..., eval: _Optional[_Union[EvalPlan, _Mapping]] = ...) -> None: ...

class MakeReply(_message.Message):
    __slots__ = ("session", "error")
    SESSION_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    session: Session
    error: _error_pb2.Error
    def __init__(self, session: _Optional[_Union[Session, _Mapping]] = ..., error: _Optional[_Union[_error_pb2.Error, _Mapping]] = ...) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("schema_version", "token", "client_id", "seed")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    TOKEN_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    token: str
    client_id: str
    seed: int
    def __init__(self, schema_version: _Optional[int] = ..., token: _Optional[str] = ..., client_id: _Optional[str] = ..., seed: _Optional[int] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("schema_version", "token", "client_id", "actions", "hold")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    TOKEN_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    HOLD_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    token: str
    client_id: str
    actions: _tensor_pb2.Tensor
    hold: _tensor_pb2.Tensor
    def __init__(self, schema_version: _Optional[int] = ..., token: _Optional[str] = ..., client_id: _Optional[str] = ..., actions: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., hold: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ...) -> None: ...

class StepReply(_message.Message):
    __slots__ = ("batch", "error")
    BATCH_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    batch: _env_pb2.Batch
    error: _error_pb2.Error
    def __init__(self, batch: _Optional[_Union[_env_pb2.Batch, _Mapping]] = ..., error: _Optional[_Union[_error_pb2.Error, _Mapping]] = ...) -> None: ...

class CloseRequest(_message.Message):
    __slots__ = ("schema_version", "token", "client_id")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    TOKEN_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    token: str
    client_id: str
    def __init__(self, schema_version: _Optional[int] = ..., token: _Optional[str] = ..., client_id: _Optional[str] = ...) -> None: ...

class Closed(_message.Message):
    __slots__ = ("envs",)
    ENVS_FIELD_NUMBER: _ClassVar[int]
    envs: int
    def __init__(self, envs: _Optional[int] = ...) -> None: ...

class CloseReply(_message.Message):
    __slots__ = ("closed", "error")
    CLOSED_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    closed: Closed
    error: _error_pb2.Error
    def __init__(self, closed: _Optional[_Union[Closed, _Mapping]] = ..., error: _Optional[_Union[_error_pb2.Error, _Mapping]] = ...) -> None: ...

class RenderRequest(_message.Message):
    __slots__ = ("schema_version", "token", "client_id", "env", "pixels_per_m")
    SCHEMA_VERSION_FIELD_NUMBER: _ClassVar[int]
    TOKEN_FIELD_NUMBER: _ClassVar[int]
    CLIENT_ID_FIELD_NUMBER: _ClassVar[int]
    ENV_FIELD_NUMBER: _ClassVar[int]
    PIXELS_PER_M_FIELD_NUMBER: _ClassVar[int]
    schema_version: int
    token: str
    client_id: str
    env: int
    pixels_per_m: int
    def __init__(self, schema_version: _Optional[int] = ..., token: _Optional[str] = ..., client_id: _Optional[str] = ..., env: _Optional[int] = ..., pixels_per_m: _Optional[int] = ...) -> None: ...

class Image(_message.Message):
    __slots__ = ("png", "width", "height")
    PNG_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    png: bytes
    width: int
    height: int
    def __init__(self, png: _Optional[bytes] = ..., width: _Optional[int] = ..., height: _Optional[int] = ...) -> None: ...

class RenderReply(_message.Message):
    __slots__ = ("image", "error")
    IMAGE_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    image: Image
    error: _error_pb2.Error
    def __init__(self, image: _Optional[_Union[Image, _Mapping]] = ..., error: _Optional[_Union[_error_pb2.Error, _Mapping]] = ...) -> None: ...
