from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ErrorCode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ERROR_CODE_UNSPECIFIED: _ClassVar[ErrorCode]
    MALFORMED_REQUEST: _ClassVar[ErrorCode]
    UNSUPPORTED_VERSION: _ClassVar[ErrorCode]
    INVALID_ARGUMENT: _ClassVar[ErrorCode]
    UNKNOWN_SCENE: _ClassVar[ErrorCode]
    UNKNOWN_TEAM: _ClassVar[ErrorCode]
    UNKNOWN_SENSOR: _ClassVar[ErrorCode]
    UNKNOWN_SESSION: _ClassVar[ErrorCode]
    WRONG_TOKEN: _ClassVar[ErrorCode]
    SESSION_CLOSED: _ClassVar[ErrorCode]
    ACTION_OUT_OF_RANGE: _ClassVar[ErrorCode]
    ACTION_SHAPE: _ClassVar[ErrorCode]
    LIMIT_EXCEEDED: _ClassVar[ErrorCode]
    PAYLOAD_TOO_LARGE: _ClassVar[ErrorCode]
    NOT_RESET: _ClassVar[ErrorCode]
    NO_LEASE: _ClassVar[ErrorCode]
    FORBIDDEN: _ClassVar[ErrorCode]
    INTERNAL: _ClassVar[ErrorCode]
    AMBIGUOUS_KEY: _ClassVar[ErrorCode]
    NOT_OWNER: _ClassVar[ErrorCode]
ERROR_CODE_UNSPECIFIED: ErrorCode
MALFORMED_REQUEST: ErrorCode
UNSUPPORTED_VERSION: ErrorCode
INVALID_ARGUMENT: ErrorCode
UNKNOWN_SCENE: ErrorCode
UNKNOWN_TEAM: ErrorCode
UNKNOWN_SENSOR: ErrorCode
UNKNOWN_SESSION: ErrorCode
WRONG_TOKEN: ErrorCode
SESSION_CLOSED: ErrorCode
ACTION_OUT_OF_RANGE: ErrorCode
ACTION_SHAPE: ErrorCode
LIMIT_EXCEEDED: ErrorCode
PAYLOAD_TOO_LARGE: ErrorCode
NOT_RESET: ErrorCode
NO_LEASE: ErrorCode
FORBIDDEN: ErrorCode
INTERNAL: ErrorCode
AMBIGUOUS_KEY: ErrorCode
NOT_OWNER: ErrorCode

class Error(_message.Message):
    __slots__ = ("code", "message", "details")
    class DetailsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    CODE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    DETAILS_FIELD_NUMBER: _ClassVar[int]
    code: ErrorCode
    message: str
    details: _containers.ScalarMap[str, str]
    def __init__(self, code: _Optional[_Union[ErrorCode, str]] = ..., message: _Optional[str] = ..., details: _Optional[_Mapping[str, str]] = ...) -> None: ...
