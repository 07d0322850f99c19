//! Timestamp and pipeline-statistics queries.

use super::context::DeviceShared;
use super::{Context, GpuError, GpuResult, vk_err};
use ash::vk;
use std::sync::Arc;

/// Pipeline-statistics counters in flag-bit order: results come back in this
/// order for the bits that are set, and asperity sets them all.
pub const PIPELINE_STATISTICS_NAMES: [&str; 11] = [
    "input_assembly_vertices",
    "input_assembly_primitives",
    "vertex_shader_invocations",
    "geometry_shader_invocations",
    "geometry_shader_primitives",
    "clipping_invocations",
    "clipping_primitives",
    "fragment_shader_invocations",
    "tessellation_control_shader_patches",
    "tessellation_evaluation_shader_invocations",
    "compute_shader_invocations",
];

/// A pool of timestamps; [`TimestampPool::read_ns`] masks the valid bits and
/// applies the device's period.
pub struct TimestampPool {
    pub(crate) raw: vk::QueryPool,
    count: u32,
    valid_mask: u64,
    period_ns: f64,
    shared: Arc<DeviceShared>,
}

fn create_pool(
    ctx: &Context,
    ty: vk::QueryType,
    count: u32,
    stats: vk::QueryPipelineStatisticFlags,
) -> GpuResult<vk::QueryPool> {
    if count == 0 {
        return Err(GpuError::Invalid(
            "a query pool needs at least one query".into(),
        ));
    }
    let info = vk::QueryPoolCreateInfo::default()
        .query_type(ty)
        .query_count(count)
        .pipeline_statistics(stats);
    unsafe { ctx.device().create_query_pool(&info, None) }.map_err(vk_err("vkCreateQueryPool"))
}

impl TimestampPool {
    /// A pool of `count` timestamp queries; errors if `count` is 0 or the queue has no valid
    /// timestamp bits.
    pub fn new(ctx: &Context, count: u32) -> GpuResult<TimestampPool> {
        let bits = ctx.info().timestamp_valid_bits;
        if bits == 0 {
            return Err(GpuError::Invalid(
                "the queue does not support timestamps".into(),
            ));
        }
        Ok(TimestampPool {
            raw: create_pool(ctx, vk::QueryType::TIMESTAMP, count, Default::default())?,
            count,
            valid_mask: if bits >= 64 {
                u64::MAX
            } else {
                (1u64 << bits) - 1
            },
            period_ns: ctx.info().timestamp_period_ns as f64,
            shared: ctx.shared.clone(),
        })
    }

    /// Number of timestamp queries in the pool.
    pub fn capacity(&self) -> u32 {
        self.count
    }

    /// Every timestamp in nanoseconds (waits for results).
    pub fn read_ns(&self) -> GpuResult<Vec<f64>> {
        let mut data = vec![0u64; self.count as usize];
        unsafe {
            self.shared.device.get_query_pool_results(
                self.raw,
                0,
                &mut data,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vk_err("vkGetQueryPoolResults"))?;
        Ok(data
            .iter()
            .map(|t| (t & self.valid_mask) as f64 * self.period_ns)
            .collect())
    }

    /// Elapsed nanoseconds between timestamps `a` and `b`, wrap-safe.
    pub fn interval_ns(&self, a: u32, b: u32) -> GpuResult<f64> {
        let t = self.read_ns()?;
        let (ta, tb) = (t[a as usize], t[b as usize]);
        let span = (self.valid_mask as f64 + 1.0) * self.period_ns;
        Ok(if tb >= ta { tb - ta } else { tb + span - ta })
    }
}

impl Drop for TimestampPool {
    fn drop(&mut self) {
        unsafe { self.shared.device.destroy_query_pool(self.raw, None) };
    }
}

/// A pool of pipeline-statistics queries counting every counter.
pub struct PipelineStatisticsPool {
    pub(crate) raw: vk::QueryPool,
    count: u32,
    shared: Arc<DeviceShared>,
}

impl PipelineStatisticsPool {
    /// A pool of `count` queries, each counting all 11 statistics; errors if `count` is 0 (the
    /// device needs `pipelineStatisticsQuery`).
    pub fn new(ctx: &Context, count: u32) -> GpuResult<PipelineStatisticsPool> {
        let all =
            vk::QueryPipelineStatisticFlags::from_raw((1 << PIPELINE_STATISTICS_NAMES.len()) - 1);
        Ok(PipelineStatisticsPool {
            raw: create_pool(ctx, vk::QueryType::PIPELINE_STATISTICS, count, all)?,
            count,
            shared: ctx.shared.clone(),
        })
    }

    /// Number of statistics queries in the pool.
    pub fn capacity(&self) -> u32 {
        self.count
    }

    /// The counters of query `index`, named in flag-bit order.
    pub fn read(&self, index: u32) -> GpuResult<Vec<(&'static str, u64)>> {
        let mut data = vec![[0u64; PIPELINE_STATISTICS_NAMES.len()]; 1];
        unsafe {
            self.shared.device.get_query_pool_results(
                self.raw,
                index,
                &mut data,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .map_err(vk_err("vkGetQueryPoolResults"))?;
        Ok(PIPELINE_STATISTICS_NAMES
            .iter()
            .copied()
            .zip(data[0])
            .collect())
    }
}

impl Drop for PipelineStatisticsPool {
    fn drop(&mut self) {
        unsafe { self.shared.device.destroy_query_pool(self.raw, None) };
    }
}
