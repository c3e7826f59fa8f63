//! Reports users read: the pruning analysis, image and vertex comparisons, frame profiles, and
//! the charts that show them. Domain code: no Vulkan here.

pub mod chart;
pub mod colormap;
pub mod compare;
pub mod influence;
pub mod interpenetration;
pub mod metrics;
pub mod profile;
pub mod pruning;
pub mod stats;
