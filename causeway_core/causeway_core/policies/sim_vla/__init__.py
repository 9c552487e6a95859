"""Small sim VLA policies (parallel / flow-matching / diffusion heads) as LeRobot policies.

Importing this package registers the ``causeway_sim_vla`` PreTrainedConfig type.
"""

from causeway_core.policies.sim_vla.configuration_sim_vla import HEAD_TYPES, SimVLAConfig
from causeway_core.policies.sim_vla.modeling_sim_vla import SimVLAPolicy
from causeway_core.policies.sim_vla.processor_sim_vla import make_sim_vla_pre_post_processors

__all__ = ["HEAD_TYPES", "SimVLAConfig", "SimVLAPolicy", "make_sim_vla_pre_post_processors"]
