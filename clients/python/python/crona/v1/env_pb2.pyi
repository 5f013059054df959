from crona.v1 import tensor_pb2 as _tensor_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Split(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SPLIT_UNSPECIFIED: _ClassVar[Split]
    SPLIT_TRAIN: _ClassVar[Split]
    SPLIT_VAL: _ClassVar[Split]

class EpisodeOrder(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    EPISODE_ORDER_UNSPECIFIED: _ClassVar[EpisodeOrder]
    EPISODE_ORDER_RANDOM: _ClassVar[EpisodeOrder]
    EPISODE_ORDER_SEQUENTIAL: _ClassVar[EpisodeOrder]

class RewardDesign(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    REWARD_DESIGN_UNSPECIFIED: _ClassVar[RewardDesign]
    REWARD_DESIGN_SINGLE_OBJECT: _ClassVar[RewardDesign]
    REWARD_DESIGN_MULTI_OBJECT: _ClassVar[RewardDesign]
SPLIT_UNSPECIFIED: Split
SPLIT_TRAIN: Split
SPLIT_VAL: Split
EPISODE_ORDER_UNSPECIFIED: EpisodeOrder
EPISODE_ORDER_RANDOM: EpisodeOrder
EPISODE_ORDER_SEQUENTIAL: EpisodeOrder
REWARD_DESIGN_UNSPECIFIED: RewardDesign
REWARD_DESIGN_SINGLE_OBJECT: RewardDesign
REWARD_DESIGN_MULTI_OBJECT: RewardDesign

class RewardConfig(_message.Message):
    __slots__ = ("design", "slack", "success_reward", "success_scale", "distance_scale", "progressive_distance_scale", "stop_penalty")
    DESIGN_FIELD_NUMBER: _ClassVar[int]
    SLACK_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_REWARD_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_SCALE_FIELD_NUMBER: _ClassVar[int]
    DISTANCE_SCALE_FIELD_NUMBER: _ClassVar[int]
    PROGRESSIVE_DISTANCE_SCALE_FIELD_NUMBER: _ClassVar[int]
    STOP_PENALTY_FIELD_NUMBER: _ClassVar[int]
    design: RewardDesign
    slack: float
    success_reward: float
    success_scale: float
    distance_scale: float
    progressive_distance_scale: float
    stop_penalty: float
    def __init__(self, design: _Optional[_Union[RewardDesign, str]] = ..., slack: _Optional[float] = ..., success_reward: _Optional[float] = ..., success_scale: _Optional[float] = ..., distance_scale: _Optional[float] = ..., progressive_distance_scale: _Optional[float] = ..., stop_penalty: _Optional[float] = ...) -> None: ...

class DepthConfig(_message.Message):
    __slots__ = ("resolution", "hfov_deg", "max_depth_m", "camera_height_m")
    RESOLUTION_FIELD_NUMBER: _ClassVar[int]
    HFOV_DEG_FIELD_NUMBER: _ClassVar[int]
    MAX_DEPTH_M_FIELD_NUMBER: _ClassVar[int]
    CAMERA_HEIGHT_M_FIELD_NUMBER: _ClassVar[int]
    resolution: int
    hfov_deg: float
    max_depth_m: float
    camera_height_m: float
    def __init__(self, resolution: _Optional[int] = ..., hfov_deg: _Optional[float] = ..., max_depth_m: _Optional[float] = ..., camera_height_m: _Optional[float] = ...) -> None: ...

class EnvConfig(_message.Message):
    __slots__ = ("scene", "num_envs", "team", "split", "order", "seed", "first_env", "total_envs", "state", "horizon", "reward", "depth")
    SCENE_FIELD_NUMBER: _ClassVar[int]
    NUM_ENVS_FIELD_NUMBER: _ClassVar[int]
    TEAM_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    ORDER_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    FIRST_ENV_FIELD_NUMBER: _ClassVar[int]
    TOTAL_ENVS_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    HORIZON_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FIELD_NUMBER: _ClassVar[int]
    scene: str
    num_envs: int
    team: str
    split: Split
    order: EpisodeOrder
    seed: int
    first_env: int
    total_envs: int
    state: bool
    horizon: int
    reward: RewardConfig
    depth: DepthConfig
    def __init__(self, scene: _Optional[str] = ..., num_envs: _Optional[int] = ..., team: _Optional[str] = ..., split: _Optional[_Union[Split, str]] = ..., order: _Optional[_Union[EpisodeOrder, str]] = ..., seed: _Optional[int] = ..., first_env: _Optional[int] = ..., total_envs: _Optional[int] = ..., state: _Optional[bool] = ..., horizon: _Optional[int] = ..., reward: _Optional[_Union[RewardConfig, _Mapping]] = ..., depth: _Optional[_Union[DepthConfig, _Mapping]] = ...) -> None: ...

class EnvSpec(_message.Message):
    __slots__ = ("scene", "scene_hash", "num_envs", "num_agents", "agent_sensors", "num_actions", "horizon", "split", "episodes", "reward", "observations", "state", "action", "step", "metrics", "first_env", "total_envs", "per_episode")
    SCENE_FIELD_NUMBER: _ClassVar[int]
    SCENE_HASH_FIELD_NUMBER: _ClassVar[int]
    NUM_ENVS_FIELD_NUMBER: _ClassVar[int]
    NUM_AGENTS_FIELD_NUMBER: _ClassVar[int]
    AGENT_SENSORS_FIELD_NUMBER: _ClassVar[int]
    NUM_ACTIONS_FIELD_NUMBER: _ClassVar[int]
    HORIZON_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    STEP_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    FIRST_ENV_FIELD_NUMBER: _ClassVar[int]
    TOTAL_ENVS_FIELD_NUMBER: _ClassVar[int]
    PER_EPISODE_FIELD_NUMBER: _ClassVar[int]
    scene: str
    scene_hash: str
    num_envs: int
    num_agents: int
    agent_sensors: _containers.RepeatedScalarFieldContainer[str]
    num_actions: int
    horizon: int
    split: Split
    episodes: int
    reward: RewardConfig
    observations: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.TensorSpec]
    state: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.TensorSpec]
    action: _tensor_pb2.TensorSpec
    step: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.TensorSpec]
    metrics: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.TensorSpec]
    first_env: int
    total_envs: int
    per_episode: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, scene: _Optional[str] = ..., scene_hash: _Optional[str] = ..., num_envs: _Optional[int] = ..., num_agents: _Optional[int] = ..., agent_sensors: _Optional[_Iterable[str]] = ..., num_actions: _Optional[int] = ..., horizon: _Optional[int] = ..., split: _Optional[_Union[Split, str]] = ..., episodes: _Optional[int] = ..., reward: _Optional[_Union[RewardConfig, _Mapping]] = ..., observations: _Optional[_Iterable[_Union[_tensor_pb2.TensorSpec, _Mapping]]] = ..., state: _Optional[_Iterable[_Union[_tensor_pb2.TensorSpec, _Mapping]]] = ..., action: _Optional[_Union[_tensor_pb2.TensorSpec, _Mapping]] = ..., step: _Optional[_Iterable[_Union[_tensor_pb2.TensorSpec, _Mapping]]] = ..., metrics: _Optional[_Iterable[_Union[_tensor_pb2.TensorSpec, _Mapping]]] = ..., first_env: _Optional[int] = ..., total_envs: _Optional[int] = ..., per_episode: _Optional[_Iterable[str]] = ...) -> None: ...

class Finals(_message.Message):
    __slots__ = ("envs", "observations", "episode_id", "metrics")
    ENVS_FIELD_NUMBER: _ClassVar[int]
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    envs: _tensor_pb2.Tensor
    observations: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.Tensor]
    episode_id: _tensor_pb2.Tensor
    metrics: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.Tensor]
    def __init__(self, envs: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., observations: _Optional[_Iterable[_Union[_tensor_pb2.Tensor, _Mapping]]] = ..., episode_id: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., metrics: _Optional[_Iterable[_Union[_tensor_pb2.Tensor, _Mapping]]] = ...) -> None: ...

class Instruction(_message.Message):
    __slots__ = ("env", "agent", "text")
    ENV_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    TEXT_FIELD_NUMBER: _ClassVar[int]
    env: int
    agent: int
    text: str
    def __init__(self, env: _Optional[int] = ..., agent: _Optional[int] = ..., text: _Optional[str] = ...) -> None: ...

class Batch(_message.Message):
    __slots__ = ("observations", "reward", "terminated", "truncated", "collided", "episode_id", "state", "finals", "instructions", "eval", "started", "per_episode")
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    TERMINATED_FIELD_NUMBER: _ClassVar[int]
    TRUNCATED_FIELD_NUMBER: _ClassVar[int]
    COLLIDED_FIELD_NUMBER: _ClassVar[int]
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    FINALS_FIELD_NUMBER: _ClassVar[int]
    INSTRUCTIONS_FIELD_NUMBER: _ClassVar[int]
    EVAL_FIELD_NUMBER: _ClassVar[int]
    STARTED_FIELD_NUMBER: _ClassVar[int]
    PER_EPISODE_FIELD_NUMBER: _ClassVar[int]
    observations: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.Tensor]
    reward: _tensor_pb2.Tensor
    terminated: _tensor_pb2.Tensor
    truncated: _tensor_pb2.Tensor
    collided: _tensor_pb2.Tensor
    episode_id: _tensor_pb2.Tensor
    state: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.Tensor]
    finals: Finals
    instructions: _containers.RepeatedCompositeFieldContainer[Instruction]
    eval: EvalProgress
    started: _tensor_pb2.Tensor
    per_episode: _containers.RepeatedCompositeFieldContainer[_tensor_pb2.Tensor]
    def __init__(self, observations: _Optional[_Iterable[_Union[_tensor_pb2.Tensor, _Mapping]]] = ..., reward: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., terminated: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., truncated: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., collided: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., episode_id: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., state: _Optional[_Iterable[_Union[_tensor_pb2.Tensor, _Mapping]]] = ..., finals: _Optional[_Union[Finals, _Mapping]] = ..., instructions: _Optional[_Iterable[_Union[Instruction, _Mapping]]] = ..., eval: _Optional[_Union[EvalProgress, _Mapping]] = ..., started: _Optional[_Union[_tensor_pb2.Tensor, _Mapping]] = ..., per_episode: _Optional[_Iterable[_Union[_tensor_pb2.Tensor, _Mapping]]] = ...) -> None: ...

class EvalProgress(_message.Message):
    __slots__ = ("episodes_done", "episodes_total", "complete", "result_id", "store_error")
    EPISODES_DONE_FIELD_NUMBER: _ClassVar[int]
    EPISODES_TOTAL_FIELD_NUMBER: _ClassVar[int]
    COMPLETE_FIELD_NUMBER: _ClassVar[int]
    RESULT_ID_FIELD_NUMBER: _ClassVar[int]
    STORE_ERROR_FIELD_NUMBER: _ClassVar[int]
    episodes_done: int
    episodes_total: int
    complete: bool
    result_id: int
    store_error: str
    def __init__(self, episodes_done: _Optional[int] = ..., episodes_total: _Optional[int] = ..., complete: _Optional[bool] = ..., result_id: _Optional[int] = ..., store_error: _Optional[str] = ...) -> None: ...
