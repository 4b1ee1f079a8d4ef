//! The GPU backend: `shaders/measures.wgsl` through wgpu, one invocation per configuration.
//!
//! Memory is bounded: a batch is streamed in chunks of at most [`MAX_CHUNK`] configurations, and
//! each chunk holds one input buffer (chunk · n reals), one output buffer and one read-back buffer
//! (chunk · 12 reals each; none where the host maps the output itself): at most 2²⁰ · 40 · 4 B ≈
//! 168 MB in f32 for 16 joints, 130 MB for REDIESTRO; never more than the adapter's
//! storage-binding limit per buffer.

use super::cpu::{all_finite, check_batch, check_shape, non_finite};
use super::wgsl::{Shape, specialization};
use super::{Eval, Evaluator, Outputs};
use crate::error::{Error, Result};
use crate::robot::{JointKind, MAX_DOF, Robot, Task, planar3};
use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;
use std::sync::mpsc;
use wgpu::util::DeviceExt;

/// The code every kernel shares (robot buffer, forward kinematics, CRBA).
const COMMON: &str = include_str!("../../shaders/common.wgsl");
/// The measures kernel.
const MEASURES: &str = include_str!("../../shaders/measures.wgsl");
/// The rollout kernel (RRODM seeding).
const ROLLOUT: &str = include_str!("../../shaders/rollout.wgsl");
/// Reals per configuration in the output.
const OUT_STRIDE: usize = 12;
/// Reals per joint in the robot buffer.
const JOINT_STRIDE: usize = 24;
/// Reals before the first joint in the robot buffer.
const BASE_STRIDE: usize = 16;
/// Threads per workgroup (`@workgroup_size` in the shader).
const WORKGROUP: u32 = 64;
/// Largest chunk of configurations per dispatch.
pub const MAX_CHUNK: usize = 1 << 20;

/// Floating-point precision of the GPU kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// 32-bit: every adapter.
    F32,
    /// 64-bit: adapters with `SHADER_F64`.
    F64,
}

impl Precision {
    fn bytes(self) -> usize {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }

    /// Parses `f32` or `f64` (`--precision`).
    pub fn parse(s: &str) -> crate::Result<Precision> {
        match s {
            "f32" => Ok(Precision::F32),
            "f64" => Ok(Precision::F64),
            _ => Err(crate::Error::invalid("--precision", format!("`{s}` is not f32 or f64"))),
        }
    }

    /// `f32` or `f64`.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// The kernel's uniform parameters; layout shared with `struct Params` in the shader.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct GpuParams {
    /// Configurations in this dispatch.
    pub count: u32,
    /// Padding to 16 bytes (uniform buffers are 16-byte aligned).
    pub pad: [u32; 3],
}

/// The rollout kernel's uniform parameters; layout shared with `struct RolloutParams`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RolloutParams {
    /// Number of joints.
    pub n: u32,
    /// 0 planar, 1 position, 2 pose.
    pub task: u32,
    /// Euler steps K.
    pub steps: u32,
    /// Candidates in this dispatch.
    pub count: u32,
    /// Sine basis functions B.
    pub basis: u32,
    /// Padding to 32 bytes.
    pub pad: [u32; 3],
}

/// The WGSL source of the measures kernel for a precision and the shape of a robot and its
/// outputs: common.wgsl (with its `alias real` line and tolerance replaced for f64), measures.wgsl
/// and what the host writes for the shape (`batch::wgsl`).
pub fn shader_source(precision: Precision, robot: &Robot, outputs: Outputs) -> String {
    measures_source(precision, robot, outputs, &pack_robot(robot))
}

/// [`shader_source`] from the robot's packed values.
fn measures_source(precision: Precision, robot: &Robot, outputs: Outputs, values: &[f64]) -> String {
    kernel_source(MEASURES, precision) + "\n" + &specialization(Shape::new(robot, outputs), values)
}

/// The WGSL source of the rollout kernel (f32).
pub fn rollout_source() -> String {
    kernel_source(ROLLOUT, Precision::F32)
}

fn kernel_source(kernel: &str, precision: Precision) -> String {
    let common = match precision {
        Precision::F32 => COMMON.to_string(),
        Precision::F64 => COMMON.replacen("alias real = f32;", "alias real = f64;", 1).replacen(
            "const TOL: real = 2e-7;\nconst HALF_EPS: real = 5.9604645e-8;",
            "const TOL: real = 4e-16;\nconst HALF_EPS: real = 1.1102230246251565e-16;",
            1,
        ),
    };
    common + "\n" + kernel
}

/// The robot's parameters as the shader reads them (module doc of `measures.wgsl`).
fn pack_robot(robot: &Robot) -> Vec<f64> {
    let mut v = vec![0.0; BASE_STRIDE + JOINT_STRIDE * robot.dof()];
    let put_frame = |v: &mut [f64], f: &crate::spatial::Frame<f64>| {
        for r in 0..3 {
            for c in 0..3 {
                v[3 * r + c] = f.rot[(r, c)];
            }
            v[9 + r] = f.pos[r];
        }
    };
    put_frame(&mut v[0..12], &robot.base);
    v[12] = 1.0 / robot.length_scale();
    v[13..16].copy_from_slice(robot.gravity.as_slice());
    for (i, j) in robot.joints.iter().enumerate() {
        let s = &mut v[BASE_STRIDE + JOINT_STRIDE * i..BASE_STRIDE + JOINT_STRIDE * (i + 1)];
        put_frame(&mut s[0..12], &j.next);
        s[12] = j.inertial.mass;
        s[13..16].copy_from_slice(j.inertial.com.as_slice());
        let t = &j.inertial.inertia;
        s[16..22].copy_from_slice(&[t[(0, 0)], t[(1, 1)], t[(2, 2)], t[(0, 1)], t[(1, 2)], t[(0, 2)]]);
        s[22] = if j.kind == JointKind::Revolute { 0.0 } else { 1.0 };
    }
    v
}

/// The bytes of `v` in f32 (the rollout kernel's buffers).
fn f32_bytes(v: &[f64]) -> Vec<u8> {
    let f: Vec<f32> = v.iter().map(|&x| x as f32).collect();
    bytemuck::cast_slice(&f).to_vec()
}

/// Values per piece of a converted upload ([`GpuEvaluator::upload`]).
const PIECE: usize = 1024;

/// `v` in f32 into `dst`, in parallel pieces of [`PIECE`], each converted on the stack and
/// copied in once; whether every value of `v` is finite, tested in the same pass.
fn write_f32(dst: wgpu::WriteOnly<[u8]>, v: &[f64]) -> bool {
    /// A piece of the destination, sent to the thread that fills it.
    struct Piece<'a>(wgpu::WriteOnly<'a, [[u8; 4]]>);
    // SAFETY: a `WriteOnly` is an exclusive pointer, Send where what it points to is; wgpu-types
    // implements that for sized targets only, and a slice of byte arrays is Send.
    unsafe impl Send for Piece<'_> {}
    let (mut rest, _) = dst.into_chunks::<4>();
    let mut pieces = Vec::with_capacity(v.len().div_ceil(PIECE));
    for src in v.chunks(PIECE) {
        let (head, tail) = rest.split_at(src.len());
        pieces.push((Piece(head), src));
        rest = tail;
    }
    pieces.into_par_iter().with_min_len(16).all(|(mut dst, src)| {
        let mut piece = [[0; 4]; PIECE];
        let mut bad = false;
        for (p, &x) in piece.iter_mut().zip(src) {
            bad |= !x.is_finite();
            *p = (x as f32).to_ne_bytes();
        }
        dst.0.copy_from_slice(&piece[..src.len()]);
        !bad
    })
}

/// The kernel's output records (`OUT_STRIDE` reals each, as in measures.wgsl) appended to `evals`
/// in parallel pieces of [`PIECE`] records, each written once straight into `evals`' spare
/// capacity, −1 (INFINITE) back to +∞. Collected through rayon's `par_extend`, each record
/// came back from a closure through memory and was copied in 16-byte loads that waited for its
/// 8-byte stores: the decoding took 10.7 % of perf's samples of planar3's batches of 131 072
/// on lavapipe (`examples/batch_kernel` in its `gpu` mode, on the AVX-512 EPYC), this way 5.9 %, and
/// the batches 0.96× the time (median of 8 alternating 1 s runs; 0.85–1.06×). Compiled for
/// AVX-512 (a `target_feature` copy of each piece's loop, here and in `write_f32`, chosen at
/// run time), the two took 27.6 % of the samples of one such run instead of 9.3 %, so both stay
/// on the baseline.
fn decode_evals<T: Pod + Sync + Into<f64>>(raw: &[T], outputs: Outputs, evals: &mut Vec<Eval>) {
    #[inline(always)]
    fn decode<T: Copy + Into<f64>>(r: &[T], outputs: Outputs) -> Eval {
        let inf = |x: f64| if x < 0.0 { f64::INFINITY } else { x };
        let r: [f64; 9] = std::array::from_fn(|i| r[i].into());
        let mut e = Eval::empty();
        e.position = [r[0], r[1], r[2]];
        if outputs.kinematic {
            e.m = [r[3], inf(r[4]), r[5], r[6]];
        }
        if outputs.dynamic {
            e.dci = r[7];
            e.cond_m = inf(r[8]);
        }
        e
    }
    let count = raw.len() / OUT_STRIDE;
    evals.reserve(count);
    let start = evals.len();
    evals.spare_capacity_mut()[..count].par_chunks_mut(PIECE).zip(raw.par_chunks(PIECE * OUT_STRIDE)).for_each(
        |(dst, src)| {
            for (d, r) in dst.iter_mut().zip(src.chunks_exact(OUT_STRIDE)) {
                d.write(decode(r, outputs));
            }
        },
    );
    // SAFETY: the `count` records after `start` were each written above (the pieces of `dst`
    // and of `raw` pair up one to one, `count` records in all).
    unsafe { evals.set_len(start + count) };
}

fn from_bytes(b: &[u8], precision: Precision) -> Vec<f64> {
    match precision {
        Precision::F64 => bytemuck::pod_collect_to_vec::<u8, f64>(b),
        Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(b).into_iter().map(f64::from).collect(),
    }
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::PRIMARY;
    wgpu::Instance::new(desc)
}

fn rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

/// The adapters found, best first.
fn sorted_adapters() -> Vec<wgpu::Adapter> {
    let mut a = pollster::block_on(instance().enumerate_adapters(wgpu::Backends::PRIMARY));
    a.sort_by_key(|a| rank(a.get_info().device_type));
    a
}

fn describe_adapter(a: &wgpu::Adapter) -> String {
    let i = a.get_info();
    let f64s = if a.features().contains(wgpu::Features::SHADER_F64) { ", f64" } else { "" };
    format!("{} ({:?}, {:?}{f64s})", i.name, i.backend, i.device_type)
}

/// Everything a measures kernel's source depends on besides the precision: the robot's values
/// (`pack_robot`, bit for bit, which also fix n), the task's rows m, and the outputs (kinematic,
/// dynamic).
type PipelineKey = (Vec<u64>, usize, bool, bool);

/// Evaluates batches with the WGSL kernel on one adapter.
pub struct GpuEvaluator {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    fallback: bool,
    /// The host writes the configurations into the input buffer and the kernel its results into a
    /// buffer the host maps (an adapter in host memory with `MAPPABLE_PRIMARY_BUFFERS`, such as
    /// lavapipe): no staging copy of the input, no copy into a read-back buffer.
    direct: bool,
    precision: Precision,
    /// The measures pipeline (with its bind-group layout) of each robot and output set compiled
    /// so far.
    pipelines: std::sync::Mutex<std::collections::HashMap<PipelineKey, (wgpu::BindGroupLayout, wgpu::ComputePipeline)>>,
    max_binding: u64,
    max_chunk: usize,
    /// The buffers of the last batch, with its chunk size, for the next batch of the same robot,
    /// outputs and chunk: new buffers cost their zero-fill on first use.
    spare: std::sync::Mutex<Option<(Buffers, usize)>>,
    rollout: std::sync::OnceLock<std::result::Result<(wgpu::BindGroupLayout, Vec<wgpu::ComputePipeline>), String>>,
}

impl GpuEvaluator {
    /// The best adapter: a hardware GPU, else the fallback (CPU) adapter.
    pub fn new(precision: Precision) -> Result<Self> {
        let adapters = sorted_adapters();
        if adapters.is_empty() {
            return Err(Error::NoAdapter {
                reason: "wgpu found no Vulkan, Metal or DX12 adapter (install mesa-vulkan-drivers for lavapipe)".into(),
            });
        }
        let usable: Vec<&wgpu::Adapter> = adapters
            .iter()
            .filter(|a| precision == Precision::F32 || a.features().contains(wgpu::Features::SHADER_F64))
            .collect();
        let Some(adapter) = usable.first() else {
            return Err(Error::NoAdapter {
                reason: format!(
                    "no adapter supports SHADER_F64 (found: {})",
                    adapters.iter().map(describe_adapter).collect::<Vec<_>>().join("; ")
                ),
            });
        };
        Self::with_adapter(adapter, precision)
    }

    /// Every usable adapter, each with its own evaluator (for `dexplore bench`).
    pub fn all(precision: Precision) -> Vec<Result<Self>> {
        sorted_adapters().iter().map(|a| Self::with_adapter(a, precision)).collect()
    }

    /// An evaluator on a given adapter.
    pub fn with_adapter(adapter: &wgpu::Adapter, precision: Precision) -> Result<Self> {
        let name = describe_adapter(adapter);
        let mut features = wgpu::Features::empty();
        if precision == Precision::F64 {
            if !adapter.features().contains(wgpu::Features::SHADER_F64) {
                return Err(Error::NoAdapter { reason: format!("{name} has no SHADER_F64") });
            }
            features |= wgpu::Features::SHADER_F64;
        }
        let info = adapter.get_info();
        // On a CPU adapter every buffer is host memory: mapping the output itself saves a copy
        // of every result (6.3 MB a batch of 131 072 in f32; the copy took about a tenth of
        // planar3's batch time).
        let direct = info.device_type == wgpu::DeviceType::Cpu
            && adapter.features().contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS);
        if direct {
            features |= wgpu::Features::MAPPABLE_PRIMARY_BUFFERS;
        }
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("dexplore"),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| Error::Gpu { reason: format!("{name}: cannot open the device: {e}") })?;

        let evaluator = Self {
            device,
            queue,
            adapter: name,
            fallback: info.device_type == wgpu::DeviceType::Cpu,
            direct,
            precision,
            pipelines: Default::default(),
            max_binding: limits.max_storage_buffer_binding_size.min(limits.max_buffer_size),
            max_chunk: MAX_CHUNK,
            spare: Default::default(),
            rollout: std::sync::OnceLock::new(),
        };
        // planar3's kernel, so that an adapter that cannot compile the measures kernel fails here.
        evaluator.pipeline(&planar3(), Outputs::ALL)?;
        Ok(evaluator)
    }

    /// The measures pipeline of a robot and output set, with its bind-group layout: its source
    /// written and compiled the first time it is asked for.
    fn pipeline(&self, robot: &Robot, outputs: Outputs) -> Result<(wgpu::BindGroupLayout, wgpu::ComputePipeline)> {
        let values = pack_robot(robot);
        let key = (values.iter().map(|v| v.to_bits()).collect(), robot.task.dim(), outputs.kinematic, outputs.dynamic);
        let mut cache = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = cache.get(&key) {
            return Ok(p.clone());
        }
        let source = measures_source(self.precision, robot, outputs, &values);
        let (layout, mut pipelines) = build_pipeline(
            &self.device,
            &format!("measures.wgsl ({}, {})", self.precision.name(), robot.name),
            source,
            std::mem::size_of::<GpuParams>() as u64,
            &[true, false],
            &["main"],
        )?;
        let p = (layout, pipelines.remove(0));
        cache.insert(key, p.clone());
        Ok(p)
    }

    /// True on a software (CPU) adapter such as lavapipe.
    pub fn is_fallback(&self) -> bool {
        self.fallback
    }

    /// The adapter's description.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Configurations per dispatch for a robot: bounded by the chunk limit ([`MAX_CHUNK`] unless
    /// lowered), the workgroup-count limit and the adapter's storage-binding size.
    pub fn chunk_size(&self, n: usize) -> usize {
        let per = (n.max(OUT_STRIDE) * self.precision.bytes()) as u64;
        let by_binding = (self.max_binding / per) as usize;
        self.max_chunk.min(by_binding).min(65535 * WORKGROUP as usize).max(1)
    }

    /// Uploads through staging memory and reads the results through a read-back buffer, as on a
    /// hardware GPU, even where the adapter lets the host map its buffers (to test that path on
    /// lavapipe).
    pub fn with_read_back_copy(mut self) -> Self {
        self.direct = false;
        self
    }

    /// Lowers the chunk limit (to bound memory further, or to test streaming).
    pub fn with_max_chunk(mut self, configs: usize) -> Self {
        self.max_chunk = configs.clamp(1, MAX_CHUNK);
        self
    }

    fn params(count: usize) -> GpuParams {
        GpuParams { count: count as u32, pad: [0; 3] }
    }

    /// Writes `v` in the kernel's precision at the start of `buf`, converted in parallel straight
    /// into `buf` itself where the evaluator maps it `direct`, else into the queue's staging
    /// memory (no vector of converted values and no copy of it), and tells whether every value is
    /// finite (tested as they are converted: no serial pass over the batch before, which took
    /// 0.12–0.15 ms of planar3's batch of 131 072 on lavapipe, about 5 ms). Mapped `direct`, a
    /// batch needs no staging buffer and no copy from it: planar3's batches on lavapipe ran at
    /// 1.01–1.12× the rate of staged ones (median 1.045×, 8 runs of 3 s, each alternating 0.2 s
    /// blocks of the two evaluators in one process; the same runs between two staged evaluators
    /// read 0.94–1.49×, median 1.02×).
    fn upload(&self, buf: &wgpu::Buffer, v: &[f64]) -> Result<bool> {
        let bytes = (v.len() * self.precision.bytes()) as u64;
        let Some(size) = wgpu::BufferSize::new(bytes) else {
            return Ok(true);
        };
        let write = |mut dst: wgpu::WriteOnly<[u8]>| match self.precision {
            Precision::F32 => write_f32(dst, v),
            Precision::F64 => {
                dst.copy_from_slice(bytemuck::cast_slice(v));
                all_finite(v)
            }
        };
        if self.direct {
            let slice = buf.slice(..bytes);
            self.map(slice, wgpu::MapMode::Write)?;
            let finite =
                write(slice.get_mapped_range_mut().map_err(|e| Error::Gpu { reason: e.to_string() })?.slice(..));
            buf.unmap();
            return Ok(finite);
        }
        let mut view = self
            .queue
            .write_buffer_with(buf, 0, size)
            .ok_or_else(|| Error::Gpu { reason: format!("{}: cannot stage {bytes} bytes for upload", self.adapter) })?;
        Ok(write(view.slice(..)))
    }

    /// Runs the kernel `reps` times on one chunk already resident on the GPU and returns the
    /// seconds per run: the kernel time without transfers.
    pub fn kernel_seconds(&self, robot: &Robot, qs: &[f64], outputs: Outputs, reps: usize) -> Result<f64> {
        check_batch(robot, qs)?;
        let n = robot.dof();
        let count = (qs.len() / n).min(self.chunk_size(n));
        let bufs = self.buffers(robot, count, outputs)?;
        self.upload(&bufs.q, &qs[..count * n])?;
        self.queue.write_buffer(&bufs.params, 0, bytemuck::bytes_of(&Self::params(count)));
        self.run(&bufs, count, false)?;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            self.run(&bufs, count, false)?;
        }
        let seconds = t.elapsed().as_secs_f64() / reps.max(1) as f64;
        self.keep(bufs, count);
        Ok(seconds)
    }

    /// Buffers for batches of `chunk` configurations: the spare ones where they fit (taken, so
    /// that two batches at once never share them), else new ones. [`Self::keep`] returns them.
    fn buffers(&self, robot: &Robot, chunk: usize, outputs: Outputs) -> Result<Buffers> {
        let n = robot.dof();
        if n > MAX_DOF {
            return Err(Error::invalid("robot", format!("{n} joints; the GPU kernel supports {MAX_DOF}")));
        }
        let (layout, pipeline) = self.pipeline(robot, outputs)?;
        let spare = self.spare.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some((bufs, c)) = spare
            && c == chunk
            && bufs.pipeline == pipeline
        {
            return Ok(bufs);
        }
        let b = self.precision.bytes() as u64;
        let make = |label, size: u64, usage| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        use wgpu::BufferUsages as U;
        let q_usage = if self.direct { U::STORAGE | U::MAP_WRITE } else { U::STORAGE | U::COPY_DST };
        let q = make("q", chunk as u64 * n as u64 * b, q_usage);
        let out_size = chunk as u64 * OUT_STRIDE as u64 * b;
        let (out, readback) = if self.direct {
            let out = make("out", out_size, U::STORAGE | U::MAP_READ);
            (out.clone(), out)
        } else {
            (make("out", out_size, U::STORAGE | U::COPY_SRC), make("readback", out_size, U::MAP_READ | U::COPY_DST))
        };
        let params = make("params", std::mem::size_of::<GpuParams>() as u64, U::UNIFORM | U::COPY_DST);
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("measures"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: q.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: out.as_entire_binding() },
            ],
        });
        Ok(Buffers {
            pipeline,
            per: Shape::new(robot, outputs).per_invocation() as u32,
            q,
            out,
            readback,
            params,
            bind,
        })
    }

    /// Keeps a batch's buffers for the next ([`Self::buffers`]).
    fn keep(&self, bufs: Buffers, chunk: usize) {
        *self.spare.lock().unwrap_or_else(|e| e.into_inner()) = Some((bufs, chunk));
    }

    /// Maps `slice` for `mode` and waits until it is mapped (after the work submitted so far).
    fn map(&self, slice: wgpu::BufferSlice<'_>, mode: wgpu::MapMode) -> Result<()> {
        let (tx, rx) = mpsc::channel();
        slice.map_async(mode, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu { reason: format!("{}: {e}", self.adapter) })?;
        rx.recv()
            .map_err(|e| Error::Gpu { reason: e.to_string() })?
            .map_err(|e| Error::Gpu { reason: format!("{}: mapping a buffer failed: {e}", self.adapter) })
    }

    /// Maps the first `size` bytes of a read-back buffer, waits for them and returns what `read`
    /// makes of them.
    fn read_back<T>(&self, buf: &wgpu::Buffer, size: u64, read: impl FnOnce(&[u8]) -> T) -> Result<T> {
        let slice = buf.slice(..size);
        self.map(slice, wgpu::MapMode::Read)?;
        let v = read(&slice.get_mapped_range().map_err(|e| Error::Gpu { reason: e.to_string() })?);
        buf.unmap();
        Ok(v)
    }

    /// Dispatches `count` configurations; with `read`, copies the results to the read-back buffer
    /// (which is the output buffer itself where the evaluator maps it `direct`).
    fn run(&self, bufs: &Buffers, count: usize, read: bool) -> Result<()> {
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("measures") });
        {
            let mut pass = enc
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("measures"), timestamp_writes: None });
            pass.set_pipeline(&bufs.pipeline);
            pass.set_bind_group(0, &bufs.bind, &[]);
            pass.dispatch_workgroups((count as u32).div_ceil(WORKGROUP * bufs.per), 1, 1);
        }
        if read && !self.direct {
            let size = (count * OUT_STRIDE * self.precision.bytes()) as u64;
            enc.copy_buffer_to_buffer(&bufs.out, 0, &bufs.readback, 0, size);
        }
        self.queue.submit([enc.finish()]);
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Gpu { reason: format!("{}: {e}", self.adapter) })?;
        Ok(())
    }
}

struct Buffers {
    pipeline: wgpu::ComputePipeline,
    /// Configurations an invocation of the pipeline evaluates.
    per: u32,
    q: wgpu::Buffer,
    out: wgpu::Buffer,
    /// Where the host reads the results: a buffer of their own, or `out` itself (`direct`).
    readback: wgpu::Buffer,
    params: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        format!("gpu: {}, {}", self.adapter, self.precision.name())
    }

    fn kind(&self) -> super::Backend {
        super::Backend::Gpu
    }

    /// Chunk after chunk, each uploaded, run and decoded before the next. On lavapipe (Mesa
    /// 22.3) each dispatch's workgroups are split into equal halves, one per thread, ahead of
    /// time: where one vCPU of the 2-core VM ran slower, perf showed the other idle about 1.1 ms
    /// of each 5 ms batch of planar3. Overlapping the host's work with it (batches of 131 072 cut
    /// into 4 chunks on two buffer sets, the next dispatch in flight while the host decoded and
    /// uploaded) took 0.97× the rate (median of 5 runs, each alternating 0.2 s blocks of the two
    /// in one process), and 8 lavapipe threads (`LP_NUM_THREADS`) did not shorten the idle time:
    /// the scheduler left them on the busy core.
    fn evaluate(&self, robot: &Robot, qs: &[f64], outputs: Outputs) -> Result<Vec<Eval>> {
        check_shape(robot, qs)?;
        let n = robot.dof();
        let total = qs.len() / n;
        let chunk = self.chunk_size(n).min(total.max(1));
        let bufs = self.buffers(robot, chunk, outputs)?;
        let mut evals = Vec::with_capacity(total);
        for start in (0..total).step_by(chunk) {
            let count = chunk.min(total - start);
            if !self.upload(&bufs.q, &qs[start * n..(start + count) * n])? {
                // Nothing is dispatched on the values written; the buffers stay for the next batch.
                self.keep(bufs, chunk);
                return Err(non_finite(qs, n));
            }
            self.queue.write_buffer(&bufs.params, 0, bytemuck::bytes_of(&Self::params(count)));
            self.run(&bufs, count, true)?;
            let size = (count * OUT_STRIDE * self.precision.bytes()) as u64;
            // Mapped ranges are aligned to wgpu::MAP_ALIGNMENT (8 bytes), enough for f64.
            self.read_back(&bufs.readback, size, |b| match self.precision {
                Precision::F32 => decode_evals::<f32>(bytemuck::cast_slice(b), outputs, &mut evals),
                Precision::F64 => decode_evals::<f64>(bytemuck::cast_slice(b), outputs, &mut evals),
            })?;
        }
        self.keep(bufs, chunk);
        Ok(evals)
    }
}

/// Compiles a kernel with an explicit layout: a uniform at binding 0, then storage buffers at
/// bindings 1, 2, … (`read_only[i]` for binding i + 1).
fn build_pipeline(
    device: &wgpu::Device,
    label: &str,
    source: String,
    uniform_size: u64,
    read_only: &[bool],
    entry_points: &[&str],
) -> Result<(wgpu::BindGroupLayout, Vec<wgpu::ComputePipeline>)> {
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    // SAFETY: as for the measures kernel, every loop is bounded; bounds checks stay on.
    let module = unsafe {
        device.create_shader_module_trusted(
            wgpu::ShaderModuleDescriptor { label: Some(label), source: wgpu::ShaderSource::Wgsl(source.into()) },
            {
                let mut checks = wgpu::ShaderRuntimeChecks::checked();
                checks.force_loop_bounding = false;
                checks
            },
        )
    };
    let mut entries = vec![wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: wgpu::BufferSize::new(uniform_size),
        },
        count: None,
    }];
    for (i, ro) in read_only.iter().enumerate() {
        entries.push(wgpu::BindGroupLayoutEntry {
            binding: i as u32 + 1,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: *ro },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        });
    }
    let layout =
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries });
    let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(label),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipelines = entry_points
        .iter()
        .map(|e| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: Some(&pl),
                module: &module,
                entry_point: Some(e),
                compilation_options: Default::default(),
                cache: None,
            })
        })
        .collect();
    if let Some(err) = pollster::block_on(scope.pop()) {
        return Err(Error::Gpu { reason: format!("shader {label} rejected: {err}") });
    }
    Ok((layout, pipelines))
}

/// The rollout setup buffer (see `rollout.wgsl`).
fn pack_rollout(p: &super::rollout::RolloutProblem) -> Vec<f64> {
    let w = &p.weights;
    let has_ref = p.reference.len() == p.targets.len();
    let mut v = vec![p.h, p.feedback, p.robot.length_scale(), if has_ref { p.reference_gain } else { 0.0 }];
    for part in [&w.r, &w.s, &w.w1, &w.w2, &w.q] {
        v.extend(part.iter());
    }
    v.extend(&p.q0);
    for (k, t) in p.targets.iter().enumerate() {
        v.extend(t.p.iter());
        v.extend(t.v.iter());
        for r in 0..3 {
            for c in 0..3 {
                v.push(t.r[(r, c)]);
            }
        }
        v.extend(t.w.iter());
        match p.reference.get(k) {
            Some(q) if has_ref => v.extend(q.iter()),
            _ => v.extend(std::iter::repeat_n(0.0, p.robot.dof())),
        }
    }
    v
}

impl super::rollout::RolloutScorer for GpuEvaluator {
    fn describe(&self) -> String {
        format!("gpu: {}, f32", self.adapter)
    }

    fn score(
        &self,
        problem: &super::rollout::RolloutProblem,
        coefs: &[f64],
    ) -> Result<Vec<super::rollout::RolloutScore>> {
        use super::rollout::RolloutScore;
        let k = problem.coefficients();
        if coefs.is_empty() || !coefs.len().is_multiple_of(k) {
            return Err(Error::Dimension {
                what: "rollout coefficient batch".into(),
                expected: coefs.len().div_ceil(k).max(1) * k,
                got: coefs.len(),
            });
        }
        let robot = &problem.robot;
        if robot.dof() > MAX_DOF {
            return Err(Error::invalid("robot", format!("{} joints; the GPU kernel supports {MAX_DOF}", robot.dof())));
        }
        let (layout, pipelines) = match self.rollout.get_or_init(|| {
            build_pipeline(
                &self.device,
                "rollout.wgsl",
                rollout_source(),
                std::mem::size_of::<RolloutParams>() as u64,
                &[true, true, true, false, false, false],
                &["main", "dynamics"],
            )
            .map_err(|e| e.to_string())
        }) {
            Ok(x) => x,
            Err(e) => return Err(Error::Gpu { reason: e.clone() }),
        };
        let count = coefs.len() / k;
        let init = |label: &str, contents: &[u8], usage| {
            self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        use wgpu::BufferUsages as U;
        let params = RolloutParams {
            n: robot.dof() as u32,
            task: match robot.task {
                Task::Planar => 0,
                Task::Position => 1,
                Task::Pose => 2,
            },
            steps: problem.steps() as u32,
            count: count as u32,
            basis: problem.basis as u32,
            pad: [0; 3],
        };
        let params_buf = init("rollout params", bytemuck::bytes_of(&params), U::UNIFORM);
        let robot_buf = init("robot", &f32_bytes(&pack_robot(robot)), U::STORAGE);
        let setup_buf = init("setup", &f32_bytes(&pack_rollout(problem)), U::STORAGE);
        let coef_buf = init("coefs", &f32_bytes(coefs), U::STORAGE);
        let size = (count * 8 * 4) as u64;
        let out = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("scores"),
            size,
            usage: U::STORAGE | U::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: U::MAP_READ | U::COPY_DST,
            mapped_at_creation: false,
        });
        let points = count * (problem.steps() + 1);
        let hist_size = (points * 2 * robot.dof() * 4) as u64;
        if hist_size > self.max_binding {
            return Err(Error::TooLarge {
                what: format!("rollout history of {count} candidates"),
                needed_bytes: hist_size,
                limit_bytes: self.max_binding,
            });
        }
        let history = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("history"),
            size: hist_size,
            usage: U::STORAGE,
            mapped_at_creation: false,
        });
        let cost_size = (points * 2 * 4) as u64;
        let costs = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("costs"),
            size: cost_size,
            usage: U::STORAGE | U::COPY_SRC,
            mapped_at_creation: false,
        });
        let cost_back = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("costs readback"),
            size: cost_size,
            usage: U::MAP_READ | U::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rollout"),
            layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: robot_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: setup_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: coef_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: out.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: history.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 6, resource: costs.as_entire_binding() },
            ],
        });
        let mut enc = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rollout") });
        for (pipeline, invocations) in pipelines.iter().zip([count, points]) {
            let mut pass =
                enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rollout"), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups((invocations as u32).div_ceil(WORKGROUP), 1, 1);
        }
        enc.copy_buffer_to_buffer(&out, 0, &readback, 0, size);
        enc.copy_buffer_to_buffer(&costs, 0, &cost_back, 0, cost_size);
        self.queue.submit([enc.finish()]);
        let raw = self.read_back(&readback, readback.size(), |b| from_bytes(b, Precision::F32))?;
        let per_point = self.read_back(&cost_back, cost_back.size(), |b| from_bytes(b, Precision::F32))?;
        let k1 = problem.steps() + 1;
        let h = problem.h;
        Ok(raw
            .chunks_exact(8)
            .zip(per_point.chunks_exact(2 * k1))
            .map(|(r, c)| {
                let trap = |j: usize| {
                    h * (0..k1).map(|k| c[2 * k + j] * if k == 0 || k + 1 == k1 { 0.5 } else { 1.0 }).sum::<f64>()
                };
                let (mu, tr) = (trap(0), trap(1));
                let obj = mu + tr + r[3] + r[4];
                if r[0] < 0.0 || !obj.is_finite() {
                    let inf = f64::INFINITY;
                    RolloutScore { objective: inf, dci: inf, torque: inf, tracking: inf, terminal: inf }
                } else {
                    RolloutScore { objective: obj, dci: mu, torque: tr, tracking: r[3], terminal: r[4] }
                }
            })
            .collect())
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_match_the_wgsl_struct_size() {
        assert_eq!(std::mem::size_of::<GpuParams>(), 16);
        assert_eq!(std::mem::size_of::<RolloutParams>(), 32);
    }

    #[test]
    fn f64_source_replaces_the_precision_lines() {
        let s = shader_source(Precision::F64, &crate::robot::planar3(), Outputs::ALL);
        assert!(s.contains("alias real = f64;") && !s.contains("alias real = f32;"));
        assert!(s.contains("const TOL: real = 4e-16;"));
    }

    #[test]
    fn packed_robot_has_the_shader_layout() {
        let r = crate::robot::rediestro();
        let v = pack_robot(&r);
        assert_eq!(v.len(), BASE_STRIDE + 7 * JOINT_STRIDE);
        assert!((v[12] - 1.0 / 0.2206505).abs() < 1e-12);
        let j = &v[BASE_STRIDE..BASE_STRIDE + JOINT_STRIDE];
        assert_eq!(j[12], 17.313);
        assert_eq!(j[22], 0.0);
    }
}
