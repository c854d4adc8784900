"""A DDS content filter on an rclpy subscription (rcl's content-filtered topics, which rclpy 7
does not wrap): a sample that fails it is dropped by DDS, by the writer (a Fast DDS writer
filters for each reader) or by the reader before it enters the reader's history, so it never
costs the node a take and never pushes a sample that passes out of a keep-last queue.

Issue 14: a stranger's flood of messages without the run token filled the per-step readers'
1000-deep histories faster than a node in its own process took from them, and evicted a graph's
own sample before it was taken: lockstep then waited for it for good (docs/failure.md).
"""

from __future__ import annotations

import ctypes
from typing import Any, ClassVar

from rclpy.subscription import Subscription


class _Allocator(ctypes.Structure):
    """rcutils_allocator_t."""

    _fields_: ClassVar[list[tuple[str, Any]]] = [
        ('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
        ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
        ('state', ctypes.c_void_p)]


class _StringArray(ctypes.Structure):
    """rcutils_string_array_t."""

    _fields_: ClassVar[list[tuple[str, Any]]] = [
        ('size', ctypes.c_size_t), ('data', ctypes.POINTER(ctypes.c_char_p)),
        ('allocator', _Allocator)]


class _Options(ctypes.Structure):
    """rcl_subscription_content_filter_options_t (which holds the rmw struct alone)."""

    _fields_: ClassVar[list[tuple[str, Any]]] = [
        ('filter_expression', ctypes.c_char_p), ('expression_parameters', _StringArray)]


_RCL: list[Any] = []
"""librcl and librcutils, loaded once (rclpy has loaded it already: this finds the same library)."""


def _rcl() -> Any:
    if not _RCL:
        rcl = ctypes.CDLL('librcl.so')
        rcl.rcl_get_zero_initialized_subscription_content_filter_options.restype = _Options
        rcl.rcl_subscription_content_filter_options_init.argtypes = [
            ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_char_p),
            ctypes.POINTER(_Options)]
        rcl.rcl_subscription_set_content_filter.argtypes = [ctypes.c_void_p,
                                                            ctypes.POINTER(_Options)]
        rcl.rcl_subscription_content_filter_options_fini.argtypes = [ctypes.c_void_p,
                                                                     ctypes.POINTER(_Options)]
        rcl.rcl_subscription_is_cft_enabled.argtypes = [ctypes.c_void_p]
        rcl.rcl_subscription_is_cft_enabled.restype = ctypes.c_bool
        _RCL.append(rcl)
        _RCL.append(ctypes.CDLL('librcutils.so'))  # rcl_reset_error() is rcutils_reset_error()
    return _RCL[0]


def set_content_filter(subscription: Subscription, expression: str,
                       parameters: list[str]) -> bool:
    """Filter ``subscription`` on the DDS-SQL ``expression`` (``%0``, ... name ``parameters``,
    string literals in single quotes); True if the middleware filters it now, False if it cannot
    (rmw without content filtering: every sample is delivered, as before). Call before the node
    spins: Fast DDS replaces the subscription's reader."""
    rcl = _rcl()
    pointer = subscription.handle.pointer
    options = rcl.rcl_get_zero_initialized_subscription_content_filter_options()
    argv = (ctypes.c_char_p * len(parameters))(*(p.encode() for p in parameters))
    if rcl.rcl_subscription_content_filter_options_init(
            pointer, expression.encode(), len(parameters), argv, ctypes.byref(options)):
        _RCL[1].rcutils_reset_error()
        return False
    try:
        if rcl.rcl_subscription_set_content_filter(pointer, ctypes.byref(options)):
            _RCL[1].rcutils_reset_error()
            return False
    finally:
        rcl.rcl_subscription_content_filter_options_fini(pointer, ctypes.byref(options))
    return content_filtered(subscription)


def content_filtered(subscription: Subscription) -> bool:
    """Whether the middleware filters ``subscription``'s samples on their content."""
    return bool(_rcl().rcl_subscription_is_cft_enabled(subscription.handle.pointer))
