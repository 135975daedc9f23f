"""``mavlink_bridge``: turn the latest ``plan`` into a MAVLink mission and upload it."""

import math

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from uav_planner_msgs.msg import Plan as PlanMsg
from uav_planner_msgs.srv import UploadMission

from .conversions import msg_to_plan
from .node_main import run_node
from .qos import LATCHED
from ..core.errors import InvalidInputError
from ..core.mission import mission_items_from_plan
from ..mavlink.upload import upload_mission

#: UploadResult.error -> UploadMission error code.
_ERROR_CODES = {
    'no_vehicle': UploadMission.Response.ERROR_NO_VEHICLE,
    'bad_url': UploadMission.Response.ERROR_NO_VEHICLE,
    'rejected': UploadMission.Response.ERROR_REJECTED,
    'timeout': UploadMission.Response.ERROR_TIMEOUT,
}


def _positive(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, floating_point_range=[
        FloatingPointRange(from_value=1e-3, to_value=3600.0, step=0.0)])


class MavlinkBridge(Node):
    """
    Keep the latest plan; ``upload_mission`` sends it to the vehicle (pymavlink).

    Parameters (ROS): ``vehicle_url``, ``timeout_s``, ``heartbeat_timeout_s``,
    ``acceptance_radius_m``.
    """

    def __init__(self, vehicle_url: str = 'udpout:127.0.0.1:14540', **kwargs) -> None:
        super().__init__('mavlink_bridge', **kwargs)
        self.declare_parameter('vehicle_url', vehicle_url, ParameterDescriptor(
            description='vehicle connection, e.g. udpout:127.0.0.1:14540 (pymavlink URL)'))
        self.declare_parameter('timeout_s', 10.0, _positive('bound on one upload [s]'))
        self.declare_parameter('heartbeat_timeout_s', 3.0,
                               _positive('wait for the vehicle heartbeat [s]'))
        self.declare_parameter('acceptance_radius_m', 2.0,
                               _positive('waypoint acceptance radius [m]'))
        self._plan_msg = None
        self.create_subscription(PlanMsg, 'plan', self._on_plan, LATCHED)
        self.create_service(UploadMission, 'upload_mission', self._on_upload,
                            callback_group=MutuallyExclusiveCallbackGroup())

    def _on_plan(self, msg: PlanMsg) -> None:
        self._plan_msg = msg

    def _on_upload(self, request, response):
        if self._plan_msg is None:
            response.error_code = UploadMission.Response.ERROR_NO_PLAN
            response.error_msg = 'no plan received yet'
            return response
        try:
            items = mission_items_from_plan(
                msg_to_plan(self._plan_msg),
                self.get_parameter('acceptance_radius_m').value)
        except InvalidInputError as err:
            response.error_code = UploadMission.Response.ERROR_INVALID_PLAN
            response.error_msg = str(err)
            return response
        if not math.isfinite(request.timeout_s):
            response.error_code = UploadMission.Response.ERROR_INVALID_INPUT
            response.error_msg = f'timeout_s must be finite, got {request.timeout_s}'
            return response
        url = request.url or self.get_parameter('vehicle_url').value
        timeout = (request.timeout_s if request.timeout_s > 0.0
                   else self.get_parameter('timeout_s').value)
        outcome = upload_mission(url, items, timeout_s=timeout,
                                 heartbeat_timeout_s=self.get_parameter(
                                     'heartbeat_timeout_s').value)
        response.success = outcome.success
        response.items_sent = outcome.items_sent if outcome.success else 0
        response.error_msg = outcome.message
        if not outcome.success:
            response.error_code = _ERROR_CODES.get(outcome.error,
                                                   UploadMission.Response.ERROR_REJECTED)
            self.get_logger().error(f'upload_mission to {url}: {outcome.message}')
        else:
            self.get_logger().info(f'upload_mission to {url}: {len(items)} items accepted '
                                   f'in {outcome.elapsed_s:.2f} s')
        return response


def main(args=None) -> int:
    """Run the mavlink_bridge node."""
    return run_node(MavlinkBridge, args)
