//! A run of a batch on a [`GpuContext`]: the run's plan (chunk and sub-batch sizes), the
//! batch's host-side records in f32, and per sub-batch its device buffers, the chunked
//! dispatches (each followed by the step-count check of [`guard`]) and the read-back of the
//! states, turned into [`Metrics`] at the end.

use super::layout::{Params, Progress};
use super::{guard, scope_error, GpuContext, GpuError, GpuOptions, GpuRun, GpuTimings};
use crate::control::Gains;
use crate::model::kinematics::RefSample;
use crate::model::Plant;
use crate::sim::{Batch, Metrics, State, StepConsts};
use std::time::{Duration, Instant};

/// What every sub-batch of a run shares: the step constants and the sizes the context's
/// limits and the options allow.
struct RunPlan {
    c: StepConsts<f32>,
    /// The horizon in steps (below `u32::MAX`, checked by [`GpuContext::run`]).
    steps: u32,
    /// Steps per dispatch.
    chunk: u32,
    /// One `Gains` per plant (else one shared).
    per_plant: bool,
    /// Plants per sub-batch.
    per_sub: usize,
    /// Bound on one wait for the device.
    timeout: Duration,
}

/// The batch in the kernel's records: the reference samples of the whole horizon, the
/// plants and the controllers' gains, in f32.
struct HostRecords {
    refs: Vec<RefSample<f32>>,
    plants: Vec<Plant<f32>>,
    gains: Vec<Gains<f32>>,
}

impl HostRecords {
    fn of(batch: &Batch) -> Self {
        let refs: Vec<RefSample<f32>> = batch
            .reference
            .table(2 * batch.steps as usize + 1, batch.mode.code());
        let plants: Vec<Plant<f32>> = (0..batch.plants.len())
            .map(|i| batch.plant::<f32>(i))
            .collect();
        let gains: Vec<Gains<f32>> = batch.controllers.iter().map(|g| g.to::<f32>()).collect();
        HostRecords {
            refs,
            plants,
            gains,
        }
    }
}

/// One sub-batch on the device: plants `first .. first + plants` of the batch, its buffers
/// and the bind group over them.
struct SubBuffers {
    /// Global index of the sub-batch's first plant.
    first: usize,
    /// Plants in the sub-batch.
    plants: usize,
    params: wgpu::Buffer,
    /// Held for the bind group: the plants and the gains, uploaded once.
    _plants: wgpu::Buffer,
    _gains: wgpu::Buffer,
    refs: wgpu::Buffer,
    states: wgpu::Buffer,
    /// The states' staging buffer and its size in bytes.
    readback: wgpu::Buffer,
    bytes: u64,
    /// The step counts, zero to start, read back after every dispatch.
    progress: wgpu::Buffer,
    progress_readback: wgpu::Buffer,
    progress_bytes: u64,
    bind: wgpu::BindGroup,
}

impl GpuContext {
    /// Run a batch: one [`Metrics`] per plant, in order, and where the time went.
    /// `progress` receives the cumulative number of plant-steps done.
    pub fn run(
        &self,
        batch: &Batch,
        opts: &GpuOptions,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<GpuRun, GpuError> {
        batch
            .check()
            .map_err(|e| GpuError::Invalid(e.to_string()))?;
        if batch.steps >= u32::MAX as u64 {
            return Err(GpuError::Invalid(format!(
                "{} steps: the kernel's step index is 32-bit",
                batch.steps
            )));
        }
        let _guard = match self.run_lock.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        self.check_lost()?;
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = self.run_scoped(batch, opts, progress);
        let val_err = pollster::block_on(val.pop());
        let oom_err = pollster::block_on(oom.pop());
        // A scope error explains a downstream failure better than the failure itself.
        if let Some(e) = oom_err.or(val_err) {
            return Err(scope_error(e));
        }
        let mut run = result?;
        self.check_lost()?;
        run.timings.pipeline = self.pipeline_time;
        Ok(run)
    }

    /// The run inside [`GpuContext::run`]'s error scopes: the batch in sub-batches, each
    /// uploaded ([`GpuContext::upload_sub_batch`]), stepped
    /// ([`GpuContext::step_sub_batch`]) and read back ([`GpuContext::read_states`]).
    fn run_scoped(
        &self,
        batch: &Batch,
        opts: &GpuOptions,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<GpuRun, GpuError> {
        let n = batch.plants.len();
        let mut timings = GpuTimings::default();
        let plan = self.plan(batch, opts);

        let t = Instant::now();
        let host = HostRecords::of(batch);
        timings.upload += t.elapsed();

        let mut out: Vec<State<f32>> = Vec::with_capacity(n);
        let mut sub_batches = 0;
        let mut dispatches = 0;
        let mut lo = 0;
        while lo < n {
            let hi = (lo + plan.per_sub).min(n);
            sub_batches += 1;

            // Upload.
            let t = Instant::now();
            let bufs = self.upload_sub_batch(&plan, &host, lo, hi);
            timings.upload += t.elapsed();

            // Stepping: one dispatch per chunk, each waited for (bounded by the timeout).
            let t = Instant::now();
            dispatches += self.step_sub_batch(&plan, &host.refs, &bufs, batch.steps, progress)?;
            timings.stepping += t.elapsed();

            // Read-back.
            let t = Instant::now();
            self.read_states(&bufs, plan.timeout, &mut out)?;
            timings.readback += t.elapsed();
            if plan.steps == 0 {
                progress(hi as u64 * batch.steps);
            }
            lo = hi;
        }

        let t = Instant::now();
        let metrics = metrics_of(batch, &out);
        timings.readback += t.elapsed();
        Ok(GpuRun {
            metrics,
            timings,
            sub_batches,
            dispatches,
        })
    }

    /// The plan of a run of `batch` under `opts` on this context.
    fn plan(&self, batch: &Batch, opts: &GpuOptions) -> RunPlan {
        RunPlan {
            c: StepConsts::<f32>::of(batch),
            steps: batch.steps as u32,
            chunk: opts.chunk_steps.clamp(1, self.max_steps_per_dispatch(opts)),
            per_plant: batch.controllers.len() != 1,
            per_sub: opts
                .max_plants_per_dispatch
                .unwrap_or(usize::MAX)
                .min(self.max_plants_per_dispatch())
                .max(1),
            timeout: opts.timeout,
        }
    }

    /// Upload plants `lo..hi`: their plants, gains and initial states, the first chunk's
    /// reference slice, and the bind group over the kernel's bindings.
    fn upload_sub_batch(
        &self,
        plan: &RunPlan,
        host: &HostRecords,
        lo: usize,
        hi: usize,
    ) -> SubBuffers {
        use wgpu::util::DeviceExt;
        let m = hi - lo;
        let (c, per_plant, refs) = (&plan.c, plan.per_plant, &host.refs);
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let g_slice = if per_plant {
            &host.gains[lo..hi]
        } else {
            &host.gains[..1]
        };
        let states: Vec<State<f32>> = (lo..hi)
            .map(|i| {
                let g = &host.gains[if per_plant { i } else { 0 }];
                State::initial_at(&host.plants[i], g, c, &refs[0])
            })
            .collect();
        let params_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: std::mem::size_of::<Params>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let plants_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("plants"),
                contents: bytemuck::cast_slice(&host.plants[lo..hi]),
                usage,
            });
        let gains_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("gains"),
                contents: bytemuck::cast_slice(g_slice),
                usage,
            });
        let ref_len = (2 * plan.chunk.min(plan.steps.max(1)) as usize + 1).min(refs.len());
        let refs_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("refs"),
                contents: bytemuck::cast_slice(&refs[..ref_len]),
                usage,
            });
        let states_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("states"),
                contents: bytemuck::cast_slice(&states),
                usage: usage | wgpu::BufferUsages::COPY_SRC,
            });
        let bytes = std::mem::size_of_val(states.as_slice()) as u64;
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // The step counts, zero to start, read back after every dispatch.
        let progress_buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("progress"),
                contents: bytemuck::cast_slice(&vec![Progress::default(); m]),
                usage: usage | wgpu::BufferUsages::COPY_SRC,
            });
        let progress_bytes = (m * std::mem::size_of::<Progress>()) as u64;
        let progress_readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("progress readback"),
            size: progress_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("afsmc"),
            layout: &self.bind_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: plants_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: gains_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: refs_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: states_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: progress_buf.as_entire_binding(),
                },
            ],
        });
        SubBuffers {
            first: lo,
            plants: m,
            params: params_buf,
            _plants: plants_buf,
            _gains: gains_buf,
            refs: refs_buf,
            states: states_buf,
            readback,
            bytes,
            progress: progress_buf,
            progress_readback,
            progress_bytes,
            bind,
        }
    }

    /// Step a sub-batch through the horizon, one dispatch per chunk, each waited for and its
    /// step counts checked ([`guard::check_progress`]). `horizon` is the batch's step count,
    /// for `progress`. Returns the dispatches issued.
    fn step_sub_batch(
        &self,
        plan: &RunPlan,
        refs: &[RefSample<f32>],
        bufs: &SubBuffers,
        horizon: u64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<usize, GpuError> {
        let (lo, m, steps) = (bufs.first, bufs.plants, plan.steps);
        let groups = (m as u32).div_ceil(self.workgroup_size);
        let mut k0 = 0u32;
        let mut dispatches_here = 0;
        while k0 < steps {
            if crate::sim::stop::requested() {
                return Err(GpuError::Interrupted);
            }
            let ns = plan.chunk.min(steps - k0);
            let p = Params::new(&plan.c, k0, ns, m as u32, plan.per_plant);
            self.queue
                .write_buffer(&bufs.params, 0, bytemuck::bytes_of(&p));
            let r = &refs[2 * k0 as usize..=2 * (k0 + ns) as usize];
            self.queue
                .write_buffer(&bufs.refs, 0, bytemuck::cast_slice(r));
            let idx = self.submit_chunk(bufs, groups);
            let chunk_at = guard::Chunk {
                index: dispatches_here,
                k0,
                nsteps: ns,
                first_plant: lo,
            };
            self.read_mapped(&bufs.progress_readback, idx, plan.timeout, |b| {
                guard::check_progress(&bytemuck::pod_collect_to_vec(b), &chunk_at)
            })??;
            dispatches_here += 1;
            k0 += ns;
            progress(lo as u64 * horizon + m as u64 * k0 as u64);
        }
        Ok(dispatches_here)
    }

    /// Encode and submit one chunk's dispatch (`groups` workgroups) and the copy of the step
    /// counts to their staging buffer, so they come back with the dispatch's own wait.
    fn submit_chunk(&self, bufs: &SubBuffers, groups: u32) -> wgpu::SubmissionIndex {
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("afsmc chunk"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("afsmc step"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bufs.bind, &[]);
            pass.dispatch_workgroups(groups, 1, 1);
        }
        // The step counts come back with the dispatch's own wait.
        enc.copy_buffer_to_buffer(
            &bufs.progress,
            0,
            &bufs.progress_readback,
            0,
            bufs.progress_bytes,
        );
        self.queue.submit([enc.finish()])
    }

    /// Copy a sub-batch's states to their staging buffer, wait for them (bounded by
    /// `timeout`) and append them to `out`.
    fn read_states(
        &self,
        bufs: &SubBuffers,
        timeout: Duration,
        out: &mut Vec<State<f32>>,
    ) -> Result<(), GpuError> {
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("afsmc readback"),
            });
        enc.copy_buffer_to_buffer(&bufs.states, 0, &bufs.readback, 0, bufs.bytes);
        let idx = self.queue.submit([enc.finish()]);
        self.read_mapped(&bufs.readback, idx, timeout, |b| {
            out.extend(bytemuck::pod_collect_to_vec::<u8, State<f32>>(b))
        })
    }
}

/// The metrics of every plant of `batch` from its final state.
fn metrics_of(batch: &Batch, states: &[State<f32>]) -> Vec<Metrics> {
    states
        .iter()
        .enumerate()
        .map(|(i, st)| {
            let g = &batch.controller_for(i).gains;
            Metrics::from_state(
                st,
                0,
                batch.steps,
                batch.dt,
                batch.mode.code().max(1),
                &g.theta0,
                g.mu0,
            )
        })
        .collect()
}
