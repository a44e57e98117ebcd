//! The kernel's noise generator on its own: the `NOISE BEGIN … NOISE END` section of
//! `shaders/noise.wgsl` compiled with a probe entry point, so a test can compare its draws
//! with `sim::noise` bit for bit (the step's use of them is covered by the parity tests).

use super::{shader_source, GpuContext, GpuError};
use std::time::Duration;

const PROBE_ENTRY: &str = r#"
@group(0) @binding(0) var<storage, read_write> probe_io: array<u32>;

// io[4i .. 4i+3] = (key, tick, channel, out): out = the deviate's bits; channel 0xffffffff:
// the deviate of the uniform word `key` itself (the word-to-deviate map alone).
@compute @workgroup_size(64)
fn noise_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&probe_io) / 4u) {
        return;
    }
    let ch = probe_io[4u * i + 2u];
    if (ch == 0xffffffffu) {
        probe_io[4u * i + 3u] = bitcast<u32>(noise_normal_word(probe_io[4u * i]));
        return;
    }
    let base = noise_tick_base(probe_io[4u * i], probe_io[4u * i + 1u]);
    probe_io[4u * i + 3u] = bitcast<u32>(noise_normal(base, ch));
}
"#;

/// The noise section of the kernel with the probe entry point.
pub fn noise_probe_source() -> String {
    let src = shader_source();
    let a = src
        .find("// NOISE BEGIN")
        .expect("shaders/noise.wgsl marks its noise section");
    let b = src
        .find("// NOISE END")
        .expect("shaders/noise.wgsl marks its noise section");
    format!("{}{PROBE_ENTRY}", &src[a..b])
}

impl GpuContext {
    /// The kernel's deviates for `(key, tick, channel)` triples, as the step draws them
    /// (channel `u32::MAX`: `noise::normal_word(key)`, the deviate of the word `key`).
    pub fn noise_probe(&self, draws: &[[u32; 3]]) -> Result<Vec<f32>, GpuError> {
        use wgpu::util::DeviceExt;
        let _guard = self.run_lock.lock().unwrap_or_else(|e| e.into_inner());
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("afsmc noise probe"),
                source: wgpu::ShaderSource::Wgsl(noise_probe_source().into()),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("afsmc noise probe"),
                layout: None,
                module: &module,
                entry_point: Some("noise_probe"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                cache: None,
            });
        let io: Vec<u32> = draws.iter().flat_map(|d| [d[0], d[1], d[2], 0]).collect();
        let bytes = (io.len() * 4) as u64;
        let buf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("afsmc noise probe io"),
                contents: bytemuck::cast_slice(&io),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            });
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("afsmc noise probe readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("afsmc noise probe"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: buf.as_entire_binding(),
            }],
        });
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("afsmc noise probe"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("afsmc noise probe"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups((draws.len() as u32).div_ceil(64), 1, 1);
        }
        enc.copy_buffer_to_buffer(&buf, 0, &readback, 0, bytes);
        let idx = self.queue.submit([enc.finish()]);
        self.read_mapped(&readback, idx, Duration::from_secs(60), |b| {
            bytemuck::cast_slice::<u8, u32>(b)
                .chunks(4)
                .map(|c| f32::from_bits(c[3]))
                .collect()
        })
    }
}
