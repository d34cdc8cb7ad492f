//! wgpu drawing for the app's 3D views, in egui's paint-callback pattern: pipelines are built
//! once and kept in egui-wgpu's `callback_resources`; each view renders its [`DrawList`] into
//! its own offscreen colour + depth target (MSAA where the adapter allows) during `prepare`, and
//! a pass-through pipeline copies the result into egui's render pass (which has no depth
//! attachment) during `paint`. Render problems are logged once and the frame is skipped.

pub mod scene;

use std::collections::{HashMap, HashSet};
use std::sync::Arc;

use egui_wgpu::wgpu;
use wgpu::util::DeviceExt;

pub use scene::{DrawList, LineVertex, OrbitCamera, SkinVertex, SkinnedMesh, SphereInstance, palette};

/// Marker sphere impostors.
pub const SPHERES_WGSL: &str = include_str!("../../shaders/spheres.wgsl");
/// Bone segments and grid lines.
pub const LINES_WGSL: &str = include_str!("../../shaders/lines.wgsl");
/// Offscreen target into egui's pass.
pub const BLIT_WGSL: &str = include_str!("../../shaders/blit.wgsl");
/// The GPU-skinned character.
pub const SKINNED_WGSL: &str = include_str!("../../shaders/skinned.wgsl");
/// Every shader with its file name (validated by a test with naga).
pub const SHADERS: &[(&str, &str)] = &[
    ("spheres.wgsl", SPHERES_WGSL),
    ("lines.wgsl", LINES_WGSL),
    ("blit.wgsl", BLIT_WGSL),
    ("skinned.wgsl", SKINNED_WGSL),
];

/// Offscreen colour format: non-sRGB, so colours pass through unchanged into egui's target.
const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The uniform block every 3D shader reads.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    view: [[f32; 4]; 4],
    proj: [[f32; 4]; 4],
    light: [f32; 4],
}

/// The uniform block of the skinned mesh.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SkinUniform {
    model: [[f32; 4]; 4],
    color: [f32; 4],
}

/// A posed skinned mesh for one frame.
#[derive(Clone)]
pub struct MeshFrame {
    /// Stable id of the mesh (its vertex and index buffers are uploaded once).
    pub mesh_id: u64,
    pub mesh: Arc<SkinnedMesh>,
    /// Joint matrices (world from bind pose), one per skin joint.
    pub joints: Vec<glam::Mat4>,
    /// Character units to the view's mm.
    pub model: glam::Mat4,
    pub color: [f32; 4],
}

/// One view's frame: what to draw and from where.
#[derive(Clone)]
pub struct ViewFrame {
    /// Stable id of the view (its offscreen target is kept between frames).
    pub view_id: u64,
    pub draw: Arc<DrawList>,
    /// A skinned mesh drawn with the markers and lines.
    pub mesh: Option<MeshFrame>,
    pub camera: OrbitCamera,
    pub clear: [f32; 4],
}

struct ViewTarget {
    size: [u32; 2],
    msaa_view: Option<wgpu::TextureView>,
    resolve_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    globals: wgpu::Buffer,
    globals_bg: wgpu::BindGroup,
    blit_bg: wgpu::BindGroup,
    ready: bool,
}

/// Pipelines and per-view targets, stored in egui-wgpu's `callback_resources`.
pub struct Renderer3d {
    /// `None` where the adapter cannot read storage buffers in vertex shaders.
    skinned: Option<(wgpu::RenderPipeline, wgpu::BindGroupLayout)>,
    meshes: HashMap<u64, (wgpu::Buffer, wgpu::Buffer, u32)>,
    spheres: wgpu::RenderPipeline,
    lines: wgpu::RenderPipeline,
    blit: wgpu::RenderPipeline,
    globals_bgl: wgpu::BindGroupLayout,
    blit_bgl: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    sample_count: u32,
    views: HashMap<u64, ViewTarget>,
    logged: HashSet<String>,
    /// Frames rendered per view (tests check the views really drew).
    pub frames_rendered: u64,
}

/// What the installed renderer draws: the marker views, and the skinned character (which
/// needs storage buffers in vertex shaders; GL-only adapters lack them).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RenderSupport {
    pub views: bool,
    pub meshes: bool,
}

/// Something went wrong building the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("wgpu rejected the 3D pipelines: {0}")]
    Pipeline(String),
}

fn block_on_ready<F: std::future::Future>(f: F) -> Option<F::Output> {
    // wgpu's native error scopes resolve at once; no executor is needed.
    let mut f = std::pin::pin!(f);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    match f.as_mut().poll(&mut cx) {
        std::task::Poll::Ready(v) => Some(v),
        std::task::Poll::Pending => None,
    }
}

impl Renderer3d {
    /// Builds the pipelines for egui's target format (`target_format`, 1 sample: the app runs
    /// eframe without MSAA; the views do their own).
    pub fn new(
        adapter: &wgpu::Adapter,
        device: &wgpu::Device,
        target_format: wgpu::TextureFormat,
    ) -> Result<Renderer3d, RenderError> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let r = Self::build(adapter, device, target_format);
        if let Some(Some(e)) = block_on_ready(scope.pop()) {
            return Err(RenderError::Pipeline(e.to_string()));
        }
        Ok(r)
    }

    fn build(
        adapter: &wgpu::Adapter,
        device: &wgpu::Device,
        target_format: wgpu::TextureFormat,
    ) -> Renderer3d {
        let color_flags = adapter.get_texture_format_features(COLOR_FORMAT).flags;
        let depth_flags = adapter.get_texture_format_features(DEPTH_FORMAT).flags;
        let sample_count = if color_flags.sample_count_supported(4) && depth_flags.sample_count_supported(4) {
            4
        } else {
            1
        };
        let module = |label: &str, src: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
        };
        let spheres_sm = module("handover spheres", SPHERES_WGSL);
        let lines_sm = module("handover lines", LINES_WGSL);
        let blit_sm = module("handover blit", BLIT_WGSL);

        let globals_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("handover globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let blit_bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("handover blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        multisampled: false,
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let layout_3d = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("handover 3d"),
            bind_group_layouts: &[Some(&globals_bgl)],
            immediate_size: 0,
        });
        let layout_blit = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("handover blit"),
            bind_group_layouts: &[Some(&blit_bgl)],
            immediate_size: 0,
        });
        let depth_state = wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        let ms = wgpu::MultisampleState { count: sample_count, mask: !0, alpha_to_coverage_enabled: false };
        let color_target = [Some(wgpu::ColorTargetState {
            format: COLOR_FORMAT,
            blend: Some(wgpu::BlendState::ALPHA_BLENDING),
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let primitive = |topology| wgpu::PrimitiveState {
            topology,
            strip_index_format: None,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: None,
            unclipped_depth: false,
            polygon_mode: wgpu::PolygonMode::Fill,
            conservative: false,
        };
        // the two 3D pipelines differ only in shader, vertex layout and topology
        let pipeline_3d = |label: &str,
                           module: &wgpu::ShaderModule,
                           buffer: wgpu::VertexBufferLayout<'_>,
                           topology: wgpu::PrimitiveTopology| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout_3d),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    buffers: &[Some(buffer)],
                    compilation_options: Default::default(),
                },
                primitive: primitive(topology),
                depth_stencil: Some(depth_state.clone()),
                multisample: ms,
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some("fs_main"),
                    targets: &color_target,
                    compilation_options: Default::default(),
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let sphere_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32, 2 => Float32x4];
        let spheres = pipeline_3d(
            "handover spheres",
            &spheres_sm,
            wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<SphereInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &sphere_attrs,
            },
            wgpu::PrimitiveTopology::TriangleList,
        );
        let line_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];
        let lines = pipeline_3d(
            "handover lines",
            &lines_sm,
            wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<LineVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &line_attrs,
            },
            wgpu::PrimitiveTopology::LineList,
        );
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("handover blit"),
            layout: Some(&layout_blit),
            vertex: wgpu::VertexState {
                module: &blit_sm,
                entry_point: Some("vs_main"),
                buffers: &[],
                compilation_options: Default::default(),
            },
            primitive: primitive(wgpu::PrimitiveTopology::TriangleList),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &blit_sm,
                entry_point: Some("fs_main"),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
                compilation_options: Default::default(),
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("handover blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let skinned =
            Self::build_skinned(adapter, device, &globals_bgl, &ms, &color_target, depth_state.clone());
        Renderer3d {
            skinned,
            meshes: HashMap::new(),
            spheres,
            lines,
            blit,
            globals_bgl,
            blit_bgl,
            sampler,
            sample_count,
            views: HashMap::new(),
            logged: HashSet::new(),
            frames_rendered: 0,
        }
    }

    fn build_skinned(
        adapter: &wgpu::Adapter,
        device: &wgpu::Device,
        globals_bgl: &wgpu::BindGroupLayout,
        ms: &wgpu::MultisampleState,
        color_target: &[Option<wgpu::ColorTargetState>],
        depth: wgpu::DepthStencilState,
    ) -> Option<(wgpu::RenderPipeline, wgpu::BindGroupLayout)> {
        let dl = adapter.get_downlevel_capabilities();
        if !dl.flags.contains(wgpu::DownlevelFlags::VERTEX_STORAGE)
            || device.limits().max_storage_buffers_per_shader_stage == 0
        {
            return None;
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let sm = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("handover skinned"),
            source: wgpu::ShaderSource::Wgsl(SKINNED_WGSL.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("handover skin"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("handover skinned"),
            bind_group_layouts: &[Some(globals_bgl), Some(&bgl)],
            immediate_size: 0,
        });
        let attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint32x4, 3 => Float32x4];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("handover skinned"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &sm,
                entry_point: Some("vs_main"),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<SkinVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attrs,
                })],
                compilation_options: Default::default(),
            },
            primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
            depth_stencil: Some(depth),
            multisample: *ms,
            fragment: Some(wgpu::FragmentState {
                module: &sm,
                entry_point: Some("fs_main"),
                targets: color_target,
                compilation_options: Default::default(),
            }),
            multiview_mask: None,
            cache: None,
        });
        match block_on_ready(scope.pop()) {
            Some(Some(e)) => {
                eprintln!("character view disabled: {e:?}");
                None
            }
            _ => Some((pipeline, bgl)),
        }
    }

    /// Whether the adapter draws the skinned character.
    pub fn draws_meshes(&self) -> bool {
        self.skinned.is_some()
    }

    /// Builds the renderer and stores it in egui-wgpu's callback resources, and says what it
    /// can draw; nothing (logged) when the adapter refuses it: the views then show a message
    /// instead of drawing.
    pub fn install(rs: &egui_wgpu::RenderState) -> RenderSupport {
        match Renderer3d::new(&rs.adapter, &rs.device, rs.target_format) {
            Ok(r) => {
                let meshes = r.draws_meshes();
                if !meshes {
                    eprintln!(
                        "character view disabled: the adapter ({}) has no storage buffers in vertex shaders",
                        rs.adapter.get_info().name
                    );
                }
                rs.renderer.write().callback_resources.insert(r);
                RenderSupport { views: true, meshes }
            }
            Err(e) => {
                eprintln!("3D views disabled: {e}");
                RenderSupport::default()
            }
        }
    }

    /// MSAA samples of the offscreen targets (4 where supported, else 1).
    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }

    fn log_once(&mut self, msg: String) {
        if self.logged.insert(msg.clone()) {
            eprintln!("3D view: {msg}");
        }
    }

    fn target(&mut self, device: &wgpu::Device, id: u64, size: [u32; 2]) -> &mut ViewTarget {
        let stale = self.views.get(&id).is_none_or(|t| t.size != size);
        if stale {
            let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
            let tex = |label: &str, format, samples, usage| {
                device
                    .create_texture(&wgpu::TextureDescriptor {
                        label: Some(label),
                        size: extent,
                        mip_level_count: 1,
                        sample_count: samples,
                        dimension: wgpu::TextureDimension::D2,
                        format,
                        usage,
                        view_formats: &[],
                    })
                    .create_view(&wgpu::TextureViewDescriptor::default())
            };
            let att = wgpu::TextureUsages::RENDER_ATTACHMENT;
            let msaa_view = (self.sample_count > 1)
                .then(|| tex("handover view msaa", COLOR_FORMAT, self.sample_count, att));
            let resolve_view = tex(
                "handover view colour",
                COLOR_FORMAT,
                1,
                att | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_SRC,
            );
            let depth_view = tex("handover view depth", DEPTH_FORMAT, self.sample_count, att);
            let globals = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("handover globals"),
                size: std::mem::size_of::<Globals>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let globals_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("handover globals"),
                layout: &self.globals_bgl,
                entries: &[wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() }],
            });
            let blit_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("handover blit"),
                layout: &self.blit_bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(&resolve_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&self.sampler),
                    },
                ],
            });
            self.views.insert(
                id,
                ViewTarget {
                    size,
                    msaa_view,
                    resolve_view,
                    depth_view,
                    globals,
                    globals_bg,
                    blit_bg,
                    ready: false,
                },
            );
        }
        self.views.get_mut(&id).expect("inserted above")
    }

    /// Renders one view into its offscreen target, recording into `encoder`.
    pub fn render_view(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        frame: &ViewFrame,
        size_px: [u32; 2],
    ) {
        let max = device.limits().max_texture_dimension_2d;
        if size_px[0] == 0 || size_px[1] == 0 || size_px[0] > max || size_px[1] > max {
            if let Some(t) = self.views.get_mut(&frame.view_id) {
                t.ready = false;
            }
            return;
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let aspect = size_px[0] as f32 / size_px[1] as f32;
        let view = frame.camera.view();
        let light_view = view.transform_vector3(glam::Vec3::new(0.4, 1.0, 0.6)).normalize();
        let globals = Globals {
            view: view.to_cols_array_2d(),
            proj: frame.camera.proj(aspect).to_cols_array_2d(),
            light: [light_view.x, light_view.y, light_view.z, 0.0],
        };
        let spheres = (!frame.draw.spheres.is_empty()).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("handover spheres"),
                contents: bytemuck::cast_slice(&frame.draw.spheres),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        let lines = (frame.draw.lines.len() >= 2).then(|| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("handover lines"),
                contents: bytemuck::cast_slice(&frame.draw.lines),
                usage: wgpu::BufferUsages::VERTEX,
            })
        });
        let mesh_draw = match (&frame.mesh, &self.skinned) {
            (Some(mf), Some((_, bgl))) if !mf.mesh.indices.is_empty() && !mf.joints.is_empty() => {
                let (vb, ib, count) = self
                    .meshes
                    .entry(mf.mesh_id)
                    .or_insert_with(|| {
                        let vb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                            label: Some("handover mesh vertices"),
                            contents: bytemuck::cast_slice(&mf.mesh.vertices),
                            usage: wgpu::BufferUsages::VERTEX,
                        });
                        let ib = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                            label: Some("handover mesh indices"),
                            contents: bytemuck::cast_slice(&mf.mesh.indices),
                            usage: wgpu::BufferUsages::INDEX,
                        });
                        (vb, ib, mf.mesh.indices.len() as u32)
                    })
                    .clone();
                let mats: Vec<[[f32; 4]; 4]> = mf.joints.iter().map(|m| m.to_cols_array_2d()).collect();
                let jb = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("handover joints"),
                    contents: bytemuck::cast_slice(&mats),
                    usage: wgpu::BufferUsages::STORAGE,
                });
                let u = SkinUniform { model: mf.model.to_cols_array_2d(), color: mf.color };
                let ub = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("handover skin"),
                    contents: bytemuck::bytes_of(&u),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
                let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("handover skin"),
                    layout: bgl,
                    entries: &[
                        wgpu::BindGroupEntry { binding: 0, resource: ub.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 1, resource: jb.as_entire_binding() },
                    ],
                });
                Some((vb, ib, count, bg))
            }
            _ => None,
        };
        let skinned_pipeline = self.skinned.as_ref().map(|(p, _)| p.clone());
        let (sp, lp) = (self.spheres.clone(), self.lines.clone());
        let t = self.target(device, frame.view_id, size_px);
        queue.write_buffer(&t.globals, 0, bytemuck::bytes_of(&globals));
        {
            let [r, g, b, a] = frame.clear.map(f64::from);
            let (view, resolve) = match &t.msaa_view {
                Some(m) => (m, Some(&t.resolve_view)),
                None => (&t.resolve_view, None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("handover view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    resolve_target: resolve,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                        store: wgpu::StoreOp::Store,
                    },
                    depth_slice: None,
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_bind_group(0, &t.globals_bg, &[]);
            if let Some(buf) = &lines {
                pass.set_pipeline(&lp);
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.draw(0..(frame.draw.lines.len() as u32 / 2 * 2), 0..1);
            }
            if let (Some((vb, ib, count, bg)), Some(pipe)) = (&mesh_draw, &skinned_pipeline) {
                pass.set_pipeline(pipe);
                pass.set_bind_group(1, bg, &[]);
                pass.set_vertex_buffer(0, vb.slice(..));
                pass.set_index_buffer(ib.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*count, 0, 0..1);
            }
            if let Some(buf) = &spheres {
                pass.set_pipeline(&sp);
                pass.set_vertex_buffer(0, buf.slice(..));
                pass.draw(0..6, 0..frame.draw.spheres.len() as u32);
            }
        }
        t.ready = true;
        if let Some(Some(e)) = block_on_ready(scope.pop()) {
            if let Some(t) = self.views.get_mut(&frame.view_id) {
                t.ready = false;
            }
            self.log_once(e.to_string());
            return;
        }
        self.frames_rendered += 1;
    }

    /// Copies a rendered view into egui's pass (the viewport is already the view's rect).
    pub fn paint_view(&self, view_id: u64, pass: &mut wgpu::RenderPass<'static>) {
        if let Some(t) = self.views.get(&view_id).filter(|t| t.ready) {
            pass.set_pipeline(&self.blit);
            pass.set_bind_group(0, &t.blit_bg, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}

/// The paint callback of one view.
pub struct ViewCallback {
    pub frame: ViewFrame,
    /// The view's rect in points (its pixel size is this times the screen's pixels per point).
    pub rect: egui::Rect,
}

impl ViewCallback {
    /// An egui paint callback drawing `frame` into `rect`.
    pub fn paint_callback(rect: egui::Rect, frame: ViewFrame) -> egui::PaintCallback {
        egui_wgpu::Callback::new_paint_callback(rect, ViewCallback { frame, rect })
    }
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let ppp = screen.pixels_per_point;
        // the same rounding egui-wgpu applies to the callback's viewport
        let min = (self.rect.min.to_vec2() * ppp).round();
        let max = (self.rect.max.to_vec2() * ppp).round();
        let size = [(max.x - min.x).max(0.0) as u32, (max.y - min.y).max(0.0) as u32];
        if let Some(r) = resources.get_mut::<Renderer3d>() {
            r.render_view(device, queue, encoder, &self.frame, size);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        if let Some(r) = resources.get::<Renderer3d>() {
            r.paint_view(self.frame.view_id, pass);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shader_parses_and_validates() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
                continue;
            }
            let src = std::fs::read_to_string(&path).unwrap();
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::all(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
            let name = path.file_name().unwrap().to_str().unwrap();
            // the compute floor's shaders (the search on the GPU) sit in the same folder
            let known = SHADERS.iter().chain(crate::gpu::SHADERS);
            assert!(
                known.clone().any(|(n, _)| *n == name),
                "{name} is in neither render's nor gpu's SHADERS"
            );
            seen += 1;
        }
        assert_eq!(seen, SHADERS.len() + crate::gpu::SHADERS.len());
    }

    #[test]
    fn gpu_types_match_the_shader_layouts() {
        // spheres: vec3 + f32 + vec4; lines: vec3 + vec4; globals: 2 mat4 + vec4
        assert_eq!(std::mem::size_of::<SphereInstance>(), 32);
        assert_eq!(std::mem::size_of::<LineVertex>(), 28);
        assert_eq!(std::mem::size_of::<Globals>(), 144);
        // skinned: vec3 + vec3 + vec4<u32> + vec4
        assert_eq!(std::mem::size_of::<SkinVertex>(), 56);
        assert_eq!(std::mem::size_of::<SkinUniform>(), 80);
    }
}
