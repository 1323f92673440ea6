//! The thesis's three networks in burn: the 3D-CNN over 15-frame clips, a 2D-CNN on the
//! latest frame and a fully connected DNN on the latest frame.
//!
//! burn 0.22 has no 3-D max-pool, so [`max_pool_2x2x2`] builds one from a 2-D max-pool over
//! height × width and a max over pairs of frames.
//!
//! The 3D-CNN comes in two forms ([`Temporal`]). The thesis's pads in time and pools with a
//! temporal stride. The causal one ([`CausalCnn3d`]) has no temporal padding and pools in time
//! with stride 1, dilating the later convolutions instead, so its output at frame t reads
//! exactly frames t − 14 … t: one pass over a sequence yields the decision at every frame
//! (sequence training), and a flying policy computes only the newest frame's slices
//! ([`Stream`]).

use burn::nn::conv::{Conv2d, Conv2dConfig, Conv3d, Conv3dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d, PaddingConfig3d, Relu};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::kernels;
use crate::vocab::{DECISION_HZ, FRAMES_KEPT, RendererKind};

/// Which network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
pub enum ModelKind {
    /// 3D-CNN over the whole clip (the thesis's main model).
    #[serde(rename = "3dcnn")]
    #[value(name = "3dcnn")]
    Cnn3d,
    /// 2D-CNN on the most recent frame.
    #[serde(rename = "cnn")]
    Cnn,
    /// Fully connected network on the most recent frame.
    #[serde(rename = "dnn")]
    Dnn,
}

impl ModelKind {
    /// All kinds, in the thesis's table order.
    pub const ALL: [ModelKind; 3] = [ModelKind::Cnn3d, ModelKind::Cnn, ModelKind::Dnn];

    /// The name used on the command line, in `--policy NAME:RUN` and in config.json.
    pub fn as_str(self) -> &'static str {
        match self {
            ModelKind::Cnn3d => "3dcnn",
            ModelKind::Cnn => "cnn",
            ModelKind::Dnn => "dnn",
        }
    }
}

/// Which features of the 3D-CNN's last feature map feed its fully connected layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FcInput {
    /// Only the most recent time step ("we connected the most recent image to the fully
    /// connected layer"): the decision reads the newest slice of the convolutions' output,
    /// whose temporal reach is the newest 10 of 15 frames.
    Latest,
    /// Every time step of the last feature map, flattened into the layer: every frame of the
    /// clip reaches the decision. The default.
    All,
}

/// How the 3D-CNN treats time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Temporal {
    /// 'same' padding in time and 2×2×2 pooling with stride 2 (the thesis's network): the
    /// newest frame's decision also sees the zero padding after it.
    Same,
    /// No padding in time, stride-1 temporal pooling and dilated convolutions after it: the
    /// decision at frame t depends on frames t − 14 … t only ([`CausalCnn3d`]). The default
    /// for new models.
    Causal,
}

/// Frames a causal 3D-CNN's decision reads: its temporal receptive field, 1 + 2 + 2 (two
/// 3-frame convolutions) + 1 (pool) + 4 + 4 (two convolutions dilated by 2) + 1 (the fully
/// connected layer reads two neighbouring time steps).
pub const CAUSAL_REACH: usize = 15;

/// The widest [`ModelConfig::frame_stride`]: a 15-frame clip then spans 43 frames, what a
/// camera's [`FrameHistory`](crate::vocab::FrameHistory) keeps ([`FRAMES_KEPT`]).
pub const MAX_FRAME_STRIDE: usize = 3;
const _: () = assert!((CAUSAL_REACH - 1) * MAX_FRAME_STRIDE < FRAMES_KEPT);

/// The most channels [`ModelConfig::channels`] allows.
pub const MAX_CHANNELS: usize = 64;

/// Which frames of an episode a clip holds: `frames` of them, `stride` apart, ending at
/// the labelled (newest) frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClipShape {
    /// Frames per clip.
    pub frames: usize,
    /// Frames between two of the clip's frames (1: consecutive).
    pub stride: usize,
}

impl ClipShape {
    /// `frames` consecutive frames.
    pub const fn consecutive(frames: usize) -> Self {
        Self { frames, stride: 1 }
    }

    /// Frames from the clip's oldest to its newest, both included.
    pub fn span(&self) -> usize {
        (self.frames - 1) * self.stride + 1
    }

    /// Indices of the clip's frames when it ends at frame `end`, oldest first. Before the
    /// episode's first frame, that frame stands in: training clips and the flying policy are
    /// padded alike.
    pub fn indices(self, end: usize) -> impl Iterator<Item = usize> {
        (0..self.frames).map(move |k| end.saturating_sub((self.frames - 1 - k) * self.stride))
    }
}

/// What a model was trained on and how it is built; saved as `config.json` beside the weights.
#[derive(Config, Debug)]
pub struct ModelConfig {
    /// Which network.
    pub kind: ModelKind,
    /// Camera frames per clip (the thesis: 15, one second at 15 Hz).
    pub clip: usize,
    /// Camera image width, pixels, as recorded.
    pub camera_width: usize,
    /// Camera image height, pixels, as recorded.
    pub camera_height: usize,
    /// The renderer that made the training frames; a policy refuses frames of another.
    pub renderer: RendererKind,
    /// Integer factor the camera image is shrunk by (box average) before the network: 1 keeps
    /// 160 × 120, 4 gives 40 × 30.
    #[config(default = 1)]
    pub downsample: usize,
    /// 3D-CNN only: which time steps feed the fully connected layer.
    #[config(default = "FcInput::Latest")]
    pub fc_input: FcInput,
    /// 3D-CNN only: how it treats time.
    #[config(default = "Temporal::Same")]
    pub temporal: Temporal,
    /// Whether the decision also reads the drone's heading relative to the goal direction
    /// (a compass or IMU reading, see [`heading_features`]).
    #[config(default = false)]
    pub reads_heading: bool,
    /// Units of a hidden fully connected layer (ReLU) between the convolutions' features
    /// and the logits, which the heading then feeds too; 0: the logits read the features
    /// directly, as in the thesis. The 3D-CNN and the CNN only (the DNN has its own hidden
    /// layers).
    #[config(default = 0)]
    pub hidden: usize,
    /// Whether the decision also reads the drone's yaw rate beside its heading (a gyro
    /// reading, see [`Compass::yaw_rate`]); needs `reads_heading`.
    #[config(default = false)]
    pub reads_yaw_rate: bool,
    /// 3D-CNN only: frames between two of a clip's frames, the newest last (1: consecutive
    /// frames, the thesis's clip of 1 s; 2: every other frame, a clip spanning 29 frames,
    /// about 2 s at 15 Hz, for the same network and cost). See [`ClipShape`].
    #[config(default = 1)]
    pub frame_stride: usize,
    /// Whether the network also learns the pilot's aim ([`crate::dataset::Label::aim`]) from
    /// its hidden layer, through one more unit that training reads and flight ignores
    /// (`train --aim-weight`); needs a hidden layer.
    #[config(default = false)]
    pub learns_aim: bool,
    /// 3D-CNN and CNN: channels of the first two convolutions; the last two have twice as
    /// many (8, the default: the thesis's 8 and 16). The DNN has no convolutions: 8 for it.
    #[config(default = 8)]
    pub channels: usize,
}

impl ModelConfig {
    /// Network input width, pixels.
    pub fn width(&self) -> usize {
        self.camera_width / self.downsample
    }

    /// Network input height, pixels.
    pub fn height(&self) -> usize {
        self.camera_height / self.downsample
    }

    /// Frames the network reads per decision: the whole clip for the 3D-CNN, else the latest.
    pub fn frames_used(&self) -> usize {
        match self.kind {
            ModelKind::Cnn3d => self.clip,
            ModelKind::Cnn | ModelKind::Dnn => 1,
        }
    }

    /// Which camera frames a decision reads: [`Self::frames_used`] of them,
    /// [`Self::frame_stride`] apart.
    pub fn clip_shape(&self) -> ClipShape {
        ClipShape {
            frames: self.frames_used(),
            stride: self.frame_stride,
        }
    }

    /// Builds the network with fresh (unseeded) weights on `device`.
    pub fn init(&self, device: &Device) -> Net {
        let _drawing = lock_weight_draws();
        drawn(self.build(device))
    }

    /// Builds the network with weights drawn from `seed`: the same seed gives the same
    /// weights, whatever other threads initialise meanwhile.
    pub fn init_seeded(&self, seed: u64, device: &Device) -> Net {
        let _drawing = lock_weight_draws();
        device.seed(seed);
        drawn(self.build(device))
    }

    /// Reads a `config.json`, older files as [`MODEL_CONFIG_HISTORY`] says.
    pub fn read(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        Self::parse(&text)
    }

    /// Parses the text of a `config.json`, as [`Self::read`] reads the file.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format!("not a model config: {e}"))?;
        upgrade_model_config(&mut value);
        let config: Self =
            serde_json::from_value(value).map_err(|e| format!("not a model config: {e}"))?;
        config.check()?;
        Ok(config)
    }

    /// Whether this is the causal 3D-CNN (see [`Temporal`]).
    pub fn is_causal(&self) -> bool {
        self.kind == ModelKind::Cnn3d && self.temporal == Temporal::Causal
    }

    /// Says why this config cannot be built: a downsample other than 1, 2, 4 or 8, an image
    /// size it does not divide (or beyond 4096 pixels, or an input under 8 × 8), a clip of
    /// more than 64 frames, a causal 3D-CNN not reading exactly [`CAUSAL_REACH`] frames, or
    /// a hidden layer on the DNN or wider than 1024 units, the yaw rate without the
    /// heading, a frame stride other than 1 to [`MAX_FRAME_STRIDE`] (1 unless a 3D-CNN), the
    /// aim learnt without a hidden layer, or channels other than 1 to [`MAX_CHANNELS`] (8
    /// for the DNN).
    pub fn check(&self) -> Result<(), String> {
        if ![1, 2, 4, 8].contains(&self.downsample) {
            return Err(format!("downsample: 1, 2, 4 or 8, not {}", self.downsample));
        }
        let (w, h, d) = (self.camera_width, self.camera_height, self.downsample);
        if !(1..=4096).contains(&w) || !(1..=4096).contains(&h) || w % d != 0 || h % d != 0 {
            return Err(format!(
                "camera_width × camera_height: {w} × {h} is not an image of at most 4096 × 4096 that downsample {d} divides"
            ));
        }
        if w / d < 8 || h / d < 8 {
            return Err(format!(
                "the input {} × {} is smaller than the networks' 8 × 8",
                w / d,
                h / d
            ));
        }
        if !(1..=64).contains(&self.clip) {
            return Err(format!("clip: 1 to 64 frames, not {}", self.clip));
        }
        if self.is_causal() && self.clip != CAUSAL_REACH {
            return Err(format!(
                "a causal 3D-CNN reads exactly {CAUSAL_REACH} frames, not a clip of {}",
                self.clip
            ));
        }
        if self.hidden > 0 && self.kind == ModelKind::Dnn {
            return Err("hidden: the dnn has three hidden layers of its own; 0 for it".into());
        }
        if self.hidden > 1024 {
            return Err(format!("hidden: at most 1024 units, not {}", self.hidden));
        }
        if self.reads_yaw_rate && !self.reads_heading {
            return Err(
                "reads_yaw_rate: the yaw rate is read beside the heading; it needs reads_heading: true"
                    .into(),
            );
        }
        if !(1..=MAX_FRAME_STRIDE).contains(&self.frame_stride) {
            return Err(format!(
                "frame_stride: 1 to {MAX_FRAME_STRIDE}, not {}",
                self.frame_stride
            ));
        }
        if self.learns_aim && self.hidden == 0 {
            return Err(
                "learns_aim: the aim is read from the hidden layer; it needs hidden above 0".into(),
            );
        }
        if !(1..=MAX_CHANNELS).contains(&self.channels) {
            return Err(format!(
                "channels: 1 to {MAX_CHANNELS}, not {}",
                self.channels
            ));
        }
        if self.channels != 8 && self.kind == ModelKind::Dnn {
            return Err(format!(
                "channels: the dnn has no convolutions; 8 for it, not {}",
                self.channels
            ));
        }
        if self.frame_stride > 1 && self.kind != ModelKind::Cnn3d {
            return Err(format!(
                "frame_stride: the {} reads the newest frame alone; 1 for it, not {}",
                self.kind.as_str(),
                self.frame_stride
            ));
        }
        Ok(())
    }

    /// Width of the convolutions' fully connected layer: the hidden layer's, else the
    /// three logits.
    fn trunk_width(&self) -> usize {
        if self.hidden > 0 { self.hidden } else { 3 }
    }

    fn build(&self, device: &Device) -> Net {
        match self.kind {
            ModelKind::Cnn3d if self.temporal == Temporal::Causal => {
                Net::CausalCnn3d(self.causal_cnn3d(device))
            }
            ModelKind::Cnn3d => Net::Cnn3d(self.cnn3d(device)),
            ModelKind::Cnn => Net::Cnn(self.cnn(device)),
            ModelKind::Dnn => Net::Dnn(Dnn {
                fc1: LinearConfig::new(self.height() * self.width(), 100).init(device),
                fc2: LinearConfig::new(100, 100).init(device),
                fc3: LinearConfig::new(100, 100).init(device),
                out: LinearConfig::new(100, 3).init(device),
                heading: self.heading_layer(3, device),
                relu: Relu::new(),
            }),
        }
    }

    /// The layer that adds the heading's features to an output of `width`, where the
    /// network reads the heading.
    fn heading_layer(&self, width: usize, device: &Device) -> Option<Linear> {
        self.reads_heading.then(|| {
            LinearConfig::new(heading_feature_count(self.reads_yaw_rate), width).init(device)
        })
    }

    /// The output layer after the hidden layer, where the network has one.
    fn out_layer(&self, device: &Device) -> Option<Linear> {
        (self.hidden > 0).then(|| LinearConfig::new(self.hidden, 3).init(device))
    }

    /// The aim's unit after the hidden layer, where the network learns the aim.
    fn aim_layer(&self, device: &Device) -> Option<Linear> {
        (self.learns_aim && self.hidden > 0).then(|| LinearConfig::new(self.hidden, 1).init(device))
    }

    fn causal_cnn3d(&self, device: &Device) -> CausalCnn3d {
        let (w, h, width, c) = (
            self.width(),
            self.height(),
            self.trunk_width(),
            self.channels,
        );
        let conv = |i, o, dilation| {
            Conv3dConfig::new([i, o], [3, 3, 3])
                .with_padding(PaddingConfig3d::Explicit(0, 1, 1))
                .with_dilation([dilation, 1, 1])
                .init(device)
        };
        CausalCnn3d {
            conv1: conv(1, c, 1),
            conv2: conv(c, c, 1),
            conv3: conv(c, 2 * c, 2),
            conv4: conv(2 * c, 2 * c, 2),
            pool: MaxPool2dConfig::new([2, 2]).init(),
            fc: LinearConfig::new(2 * c * 2 * (h / 4) * (w / 4), width).init(device),
            heading: self.heading_layer(width, device),
            out: self.out_layer(device),
            aim: self.aim_layer(device),
            relu: Relu::new(),
        }
    }

    fn cnn3d(&self, device: &Device) -> Cnn3d {
        let (w, h, width, c) = (
            self.width(),
            self.height(),
            self.trunk_width(),
            self.channels,
        );
        let conv = |i, o| {
            Conv3dConfig::new([i, o], [3, 3, 3])
                .with_padding(PaddingConfig3d::Same)
                .init(device)
        };
        let steps = match self.fc_input {
            FcInput::Latest => 1,
            FcInput::All => self.clip.div_ceil(2).div_ceil(2),
        };
        Cnn3d {
            conv1: conv(1, c),
            conv2: conv(c, c),
            conv3: conv(c, 2 * c),
            conv4: conv(2 * c, 2 * c),
            pool: MaxPool2dConfig::new([2, 2]).init(),
            fc: LinearConfig::new(2 * c * steps * (h / 4) * (w / 4), width).init(device),
            heading: self.heading_layer(width, device),
            out: self.out_layer(device),
            aim: self.aim_layer(device),
            relu: Relu::new(),
        }
    }

    fn cnn(&self, device: &Device) -> Cnn {
        let (w, h, width, c) = (
            self.width(),
            self.height(),
            self.trunk_width(),
            self.channels,
        );
        let conv = |i, o| {
            Conv2dConfig::new([i, o], [3, 3])
                .with_padding(PaddingConfig2d::Same)
                .init(device)
        };
        Cnn {
            conv1: conv(1, c),
            conv2: conv(c, c),
            conv3: conv(c, 2 * c),
            conv4: conv(2 * c, 2 * c),
            pool: MaxPool2dConfig::new([2, 2]).init(),
            fc: LinearConfig::new(2 * c * (h / 4) * (w / 4), width).init(device),
            heading: self.heading_layer(width, device),
            out: self.out_layer(device),
            aim: self.aim_layer(device),
            relu: Relu::new(),
        }
    }
}

/// How `config.json` files written by older kestrels read: each field they lack, with the
/// value they were built with, or the name it had. The one place that knows a config's
/// history; [`ModelConfig::read`] and `train --resume` read through it.
///
/// | field | older files | since |
/// |---|---|---|
/// | `downsample` | absent: 1 (160 × 120 input) | the `cpu` preset |
/// | `fc_input` | absent: `latest` | the 3D-CNN's `--fc-input` |
/// | `temporal` | absent: `same` (the thesis's padded network) | the causal 3D-CNN |
/// | `reads_heading` | named `heading`; absent: `false` | the heading input |
/// | `hidden` | absent: 0 | `--hidden` |
/// | `reads_yaw_rate` | named `yaw_rate`; absent: `false` | `--yaw-rate` |
/// | `frame_stride` | absent: 1 (consecutive frames) | `--frame-stride` |
/// | `learns_aim` | absent: `false` | `--aim-weight` |
/// | `channels` | absent: 8 (the thesis's 8 and 16) | `--channels` |
pub const MODEL_CONFIG_HISTORY: [(&str, Option<&str>, &str); 9] = [
    ("downsample", None, "1"),
    ("fc_input", None, "\"latest\""),
    ("temporal", None, "\"same\""),
    ("reads_heading", Some("heading"), "false"),
    ("hidden", None, "0"),
    ("reads_yaw_rate", Some("yaw_rate"), "false"),
    ("frame_stride", None, "1"),
    ("learns_aim", None, "false"),
    ("channels", None, "8"),
];

/// Brings a model config written by an older kestrel up to today's fields, by
/// [`MODEL_CONFIG_HISTORY`].
pub(crate) fn upgrade_model_config(config: &mut serde_json::Value) {
    if let Some(fields) = config.as_object_mut() {
        for (name, old_name, value) in MODEL_CONFIG_HISTORY {
            if let Some(old) = old_name.and_then(|old| fields.remove(old)) {
                fields.entry(name).or_insert(old);
            }
            fields
                .entry(name)
                .or_insert_with(|| serde_json::from_str(value).expect("the table holds JSON"));
        }
    }
}

/// `net` with every weight drawn now. burn draws a parameter's initial value lazily, at its
/// first use; drawn here, under [`lock_weight_draws`], the draws happen in the module's field
/// order (the order a first forward pass uses them in) and while the seed is this thread's.
fn drawn(net: Net) -> Net {
    struct Draw;
    impl burn::module::ModuleVisitor for Draw {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            param.val();
        }
    }
    net.visit(&mut Draw);
    net
}

/// burn seeds a backend's random generator for the whole process, so a seeded draw of initial
/// weights must not interleave with another thread's draw (parallel tests, or a policy loaded
/// while training). Every weight initialisation here holds this lock.
fn lock_weight_draws() -> std::sync::MutexGuard<'static, ()> {
    static DRAWS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    DRAWS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// One of the three networks.
#[derive(Module, Debug)]
pub enum Net {
    /// See [`Cnn3d`].
    Cnn3d(Cnn3d),
    /// See [`CausalCnn3d`].
    CausalCnn3d(CausalCnn3d),
    /// See [`Cnn`].
    Cnn(Cnn),
    /// See [`Dnn`].
    Dnn(Dnn),
}

impl Net {
    /// What the network computes from the frames alone: the logits for left, straight,
    /// right where it has no hidden layer, else the hidden layer's input; [`Self::head`]
    /// turns it into logits.
    ///
    /// # Shapes
    /// - `frames`: `[batch, frames_used, height, width]`, gray levels scaled to 0–1, oldest
    ///   frame first.
    /// - output: `[batch, 3]`, or `[batch, hidden]` with a hidden layer.
    pub fn trunk(&self, frames: Tensor<4>) -> Tensor<2> {
        self.trunk_traced(frames, &mut Trace::default())
    }

    /// [`Self::trunk`], noting each layer's activations in `trace` (the layers of
    /// [`Self::traced_layers`], in order).
    pub fn trunk_traced(&self, frames: Tensor<4>, trace: &mut Trace) -> Tensor<2> {
        match self {
            Net::Cnn3d(m) => m.forward(frames, trace),
            Net::CausalCnn3d(m) => {
                let trunk = m.sequence(frames, trace);
                let [batch, steps, width] = trunk.dims();
                trunk.narrow(1, steps - 1, 1).reshape([batch, width])
            }
            Net::Cnn(m) => m.forward(frames, trace),
            Net::Dnn(m) => m.forward(frames, trace),
        }
    }

    /// The layers a [`Trace`] notes, input end first: the convolutions, or the DNN's hidden
    /// layers.
    pub fn traced_layers(&self) -> &'static [&'static str] {
        match self {
            Net::Cnn3d(_) | Net::CausalCnn3d(_) | Net::Cnn(_) => {
                &["conv1", "conv2", "conv3", "conv4"]
            }
            Net::Dnn(_) => &["fc1", "fc2", "fc3"],
        }
    }

    /// The logits for left, straight, right: [`Self::trunk`]'s output plus the heading's
    /// term where the network reads the heading (`features`: `[batch,
    /// heading_feature_count]` from [`heading_features`]; other networks ignore it),
    /// through the hidden layer's ReLU and output layer where it has one. What training,
    /// evaluation and flight all call.
    pub fn logits(&self, frames: Tensor<4>, features: Tensor<2>) -> Tensor<2> {
        self.head(self.trunk(frames), features)
    }

    /// [`Self::logits`], and where the network learns the aim ([`ModelConfig::learns_aim`])
    /// its estimate of the pilot's aim over [`AIM_SCALE`](super::data::AIM_SCALE), `[batch]`,
    /// from the same hidden layer. What training calls; flight asks the logits alone.
    pub fn logits_and_aim(
        &self,
        frames: Tensor<4>,
        features: Tensor<2>,
    ) -> (Tensor<2>, Option<Tensor<1>>) {
        let (head, aim) = match self {
            Net::Cnn3d(m) => (Head::new(&m.heading, &m.out), &m.aim),
            Net::CausalCnn3d(m) => (Head::new(&m.heading, &m.out), &m.aim),
            Net::Cnn(m) => (Head::new(&m.heading, &m.out), &m.aim),
            Net::Dnn(m) => (Head::new(&m.heading, &None), &None),
        };
        let hidden = head.hidden(self.trunk(frames), features);
        let aim = aim.as_ref().map(|fc| {
            let out = kernels::linear(fc, hidden.clone());
            let batch = out.dims()[0];
            out.reshape([batch])
        });
        (head.output(hidden), aim)
    }

    /// Logits (`[..., 3]`) from a trunk output (`[..., 3]` or `[..., hidden]`) and the
    /// heading's features (`[..., heading_feature_count]`), as [`Self::logits`]
    /// computes them: [`Head::logits`] of this network's head.
    pub fn head<const D: usize>(&self, trunk: Tensor<D>, features: Tensor<D>) -> Tensor<D> {
        let head = match self {
            Net::Cnn3d(m) => Head::new(&m.heading, &m.out),
            Net::CausalCnn3d(m) => Head::new(&m.heading, &m.out),
            Net::Cnn(m) => Head::new(&m.heading, &m.out),
            Net::Dnn(m) => Head::new(&m.heading, &None),
        };
        head.logits(trunk, features)
    }
}

/// What a forward pass noted of its layers when asked ([`Trace::on`]): each layer's mean
/// activation per channel (per unit for a fully connected layer), after its ReLU, over time
/// and space: one `[batch, channels]` tensor per layer of [`Net::traced_layers`]. Off by
/// default, when it notes nothing.
#[derive(Debug, Default)]
pub struct Trace(Option<Vec<Tensor<2>>>);

impl Trace {
    /// A trace that notes.
    pub fn on() -> Self {
        Self(Some(Vec::new()))
    }

    /// Notes `x` (`[batch, channels, …]`), outside autodiff's graph.
    fn note<const D: usize>(&mut self, x: &Tensor<D>) {
        if let Some(layers) = &mut self.0 {
            let [b, c] = [x.dims()[0], x.dims()[1]];
            let flat: Tensor<3> = x.clone().detach().reshape([b as i32, c as i32, -1]);
            layers.push(flat.mean_dim(2).reshape([b, c]));
        }
    }

    /// The noted layers, input end first (none when off).
    pub fn layers(self) -> Vec<Tensor<2>> {
        self.0.unwrap_or_default()
    }
}

/// Replaces, output end first, the layers of `$a` by those of `$b` while `$n` > 0: first the
/// optional layers present in `$a`, then the others; counts them instead without `$b`.
macro_rules! top_layers {
    ($a:ident, $b:ident, $n:ident; $($opt:ident)*; $($layer:ident)*) => {{
        $(if $n > 0 && $a.$opt.is_some() {
            $a.$opt = $b.$opt;
            $n -= 1;
        })*
        $(if $n > 0 {
            $a.$layer = $b.$layer;
            $n -= 1;
        })*
    }};
    ($a:ident; $($opt:ident)*; $($layer:ident)*) => {
        0 $(+ usize::from($a.$opt.is_some()))* $(+ { let _ = &$a.$layer; 1 })*
    };
}

impl Net {
    /// Its layers with weights: convolutions and fully connected layers, the heading's among
    /// them where it reads the heading.
    pub fn layers(&self) -> usize {
        match self {
            Net::Cnn3d(a) => top_layers!(a; out heading; fc conv4 conv3 conv2 conv1),
            Net::CausalCnn3d(a) => top_layers!(a; out heading; fc conv4 conv3 conv2 conv1),
            Net::Cnn(a) => top_layers!(a; out heading; fc conv4 conv3 conv2 conv1),
            Net::Dnn(a) => top_layers!(a; heading; out fc3 fc2 fc1),
        }
    }

    /// This network with its top `layers` layers (of [`Self::layers`], the output end
    /// first) taken from `fresh`, a network of the same config: the cascading randomisation
    /// of Adebayo et al. (2018), which a saliency method must not survive unchanged.
    ///
    /// # Panics
    /// If `fresh` is another kind of network.
    pub fn with_top_layers_of(self, fresh: Net, layers: usize) -> Net {
        let mut n = layers;
        match (self, fresh) {
            (Net::Cnn3d(mut a), Net::Cnn3d(b)) => {
                top_layers!(a, b, n; out heading; fc conv4 conv3 conv2 conv1);
                Net::Cnn3d(a)
            }
            (Net::CausalCnn3d(mut a), Net::CausalCnn3d(b)) => {
                top_layers!(a, b, n; out heading; fc conv4 conv3 conv2 conv1);
                Net::CausalCnn3d(a)
            }
            (Net::Cnn(mut a), Net::Cnn(b)) => {
                top_layers!(a, b, n; out heading; fc conv4 conv3 conv2 conv1);
                Net::Cnn(a)
            }
            (Net::Dnn(mut a), Net::Dnn(b)) => {
                top_layers!(a, b, n; heading; out fc3 fc2 fc1);
                Net::Dnn(a)
            }
            _ => panic!("with_top_layers_of: `fresh` is another kind of network"),
        }
    }
}

/// The layers of a network after its trunk: the heading's linear term, where it reads the
/// heading, and the output layer behind the hidden layer's ReLU, where it has one. (The
/// layers stay fields of each network, so that the weight files keep their names.)
struct Head<'a> {
    heading: Option<&'a Linear>,
    out: Option<&'a Linear>,
}

impl<'a> Head<'a> {
    fn new(heading: &'a Option<Linear>, out: &'a Option<Linear>) -> Self {
        Self {
            heading: heading.as_ref(),
            out: out.as_ref(),
        }
    }

    /// The logits from a trunk output and the heading's features.
    fn logits<const D: usize>(&self, trunk: Tensor<D>, features: Tensor<D>) -> Tensor<D> {
        self.output(self.hidden(trunk, features))
    }

    /// The hidden layer's activations (after its ReLU) where the network has one, else the
    /// logits: the trunk output plus the heading's term.
    fn hidden<const D: usize>(&self, trunk: Tensor<D>, features: Tensor<D>) -> Tensor<D> {
        let x = match self.heading {
            Some(fc) => trunk + kernels::linear(fc, features),
            None => trunk,
        };
        match self.out {
            Some(_) => burn::tensor::activation::relu(x),
            None => x,
        }
    }

    /// The logits from [`Self::hidden`]'s output.
    fn output<const D: usize>(&self, hidden: Tensor<D>) -> Tensor<D> {
        match self.out {
            Some(out) => kernels::linear(out, hidden),
            None => hidden,
        }
    }
}

/// What the drone's own sensors say beside its camera at one decision.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Compass {
    /// Heading, radians: 0 faces the goal, positive is left.
    pub heading: f32,
    /// Yaw rate, radians per second (positive turns left): the heading's change since the
    /// previous frame over one decision period ([`yaw_rate`]), 0 at an episode's first frame.
    pub yaw_rate: f32,
}

impl Compass {
    /// The reading in a mirror: heading and yaw rate negated.
    pub fn mirrored(self) -> Self {
        Self {
            heading: -self.heading,
            yaw_rate: -self.yaw_rate,
        }
    }
}

impl From<f32> for Compass {
    /// A heading, with the drone not turning.
    fn from(heading: f32) -> Self {
        Self {
            heading,
            yaw_rate: 0.0,
        }
    }
}

/// The yaw rate between two consecutive frames' headings, radians per second: their
/// difference (wrapped to ±π) times [`DECISION_HZ`]. Training and flight both compute it here.
pub fn yaw_rate(previous: f32, heading: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let d = (heading - previous + PI).rem_euclid(TAU) - PI;
    d * DECISION_HZ as f32
}

/// How many numbers [`heading_features`] gives.
pub const fn heading_feature_count(yaw_rate: bool) -> usize {
    if yaw_rate { 3 } else { 2 }
}

/// What a heading-reading network sees of the [`Compass`]: the heading and its magnitude,
/// so that one linear layer can steer back towards the goal and turn more often the farther
/// it has strayed, then, with `yaw_rate`, the yaw rate, so that it can tell where a turn
/// under way will carry the heading. Mirroring negates the heading and the yaw rate, which
/// swaps the signs of the first and third features and keeps the second.
pub fn heading_features(compass: Compass, yaw_rate: bool) -> impl Iterator<Item = f32> {
    let rate = yaw_rate.then_some(compass.yaw_rate);
    [compass.heading, compass.heading.abs()]
        .into_iter()
        .chain(rate)
}

/// Conv3d 3×3×3 ×C twice, max-pool 2×2×2, Conv3d 3×3×3 ×2C twice (C:
/// [`ModelConfig::channels`], 8 by default), max-pool 2×2×2, one fully connected layer to 3
/// logits (or to [`ModelConfig::hidden`] units, then ReLU and a layer to 3 logits); ReLU after
/// every convolution; 'same' padding.
#[derive(Module, Debug)]
pub struct Cnn3d {
    conv1: Conv3d,
    conv2: Conv3d,
    conv3: Conv3d,
    conv4: Conv3d,
    pool: MaxPool2d,
    fc: Linear,
    heading: Option<Linear>,
    out: Option<Linear>,
    aim: Option<Linear>,
    relu: Relu,
}

impl Cnn3d {
    /// The trunk output ([`Net::trunk`]).
    ///
    /// # Shapes
    /// `[batch, clip, height, width]` → `[batch, 3 or hidden]`.
    pub fn forward(&self, frames: Tensor<4>, trace: &mut Trace) -> Tensor<2> {
        let x: Tensor<5> = frames.unsqueeze_dim(1);
        let x = self.relu.forward(self.conv1.forward(x));
        trace.note(&x);
        let x = self.relu.forward(self.conv2.forward(x));
        trace.note(&x);
        let x = max_pool_2x2x2(&self.pool, x);
        let x = self.relu.forward(self.conv3.forward(x));
        trace.note(&x);
        let x = self.relu.forward(self.conv4.forward(x));
        trace.note(&x);
        let x = max_pool_2x2x2(&self.pool, x);
        let [batch, channels, steps, h, w] = x.dims();
        // The layer's width says which reading it was built for (see `FcInput`).
        let x = if self.fc.weight.dims()[0] == channels * h * w {
            x.narrow(2, steps - 1, 1)
        } else {
            x
        };
        kernels::linear(&self.fc, x.reshape([batch as i32, -1]))
    }
}

/// The causal 3D-CNN: Conv3d 3×3×3 ×C twice, max-pool 2×2 in space and over 2 neighbouring
/// frames in time (stride 1), Conv3d 3×3×3 ×2C twice dilated by 2 frames (C:
/// [`ModelConfig::channels`], 8 by default), max-pool 2×2 in space, one fully connected layer
/// over the last two time steps (to 3 logits, or to [`ModelConfig::hidden`] units, then ReLU
/// and a layer to 3 logits); ReLU after every convolution; 'same' padding in space, none in
/// time (see [`Temporal`]).
#[derive(Module, Debug)]
pub struct CausalCnn3d {
    conv1: Conv3d,
    conv2: Conv3d,
    conv3: Conv3d,
    conv4: Conv3d,
    pool: MaxPool2d,
    fc: Linear,
    heading: Option<Linear>,
    out: Option<Linear>,
    aim: Option<Linear>,
    relu: Relu,
}

impl CausalCnn3d {
    /// The trunk output ([`Net::trunk`]) at every frame that has [`CAUSAL_REACH`] − 1 frames
    /// before it.
    ///
    /// # Shapes
    /// `[batch, frames, height, width]` (frames ≥ [`CAUSAL_REACH`], oldest first) →
    /// `[batch, frames − 14, 3 or hidden]`: entry s is for the clip of frames s … s + 14.
    pub fn forward_sequence(&self, frames: Tensor<4>) -> Tensor<3> {
        self.sequence(frames, &mut Trace::default())
    }

    /// [`Self::forward_sequence`], noting the convolutions' activations in `trace`.
    fn sequence(&self, frames: Tensor<4>, trace: &mut Trace) -> Tensor<3> {
        let x: Tensor<5> = frames.unsqueeze_dim(1);
        let x = kernels::conv_relu(&self.conv1, x);
        trace.note(&x);
        let x = kernels::conv_relu(&self.conv2, x);
        trace.note(&x);
        let x = kernels::pool(&self.pool, x, 1);
        let x = kernels::conv_relu(&self.conv3, x);
        trace.note(&x);
        let x = kernels::conv_relu(&self.conv4, x);
        trace.note(&x);
        self.fc_pairs(kernels::pool(&self.pool, x, 0))
    }

    /// The fully connected layer on each pair of neighbouring time steps of the last
    /// feature map: `[batch, channels, steps, h, w]` → `[batch, steps − 1, 3 or hidden]`.
    fn fc_pairs(&self, x: Tensor<5>) -> Tensor<3> {
        let [b, c, t, h, w] = x.dims();
        let steps: Tensor<3> = x.permute([0, 2, 1, 3, 4]).reshape([b, t, c * h * w]);
        let pairs = Tensor::cat(
            vec![steps.clone().narrow(1, 0, t - 1), steps.narrow(1, 1, t - 1)],
            2,
        );
        kernels::linear(&self.fc, pairs)
    }

    /// A fresh [`Stream`] for one flight.
    pub fn stream(&self) -> Stream {
        Stream::default()
    }

    /// Feeds the newest frame, `[1, 1, height, width]`, to `stream`. Returns the trunk output
    /// of the clip ending at it once [`CAUSAL_REACH`] frames have been fed, computing only
    /// the newest time step of every layer: the same values as [`Self::forward_sequence`] on
    /// those 15 frames.
    pub fn step(&self, stream: &mut Stream, frame: Tensor<4>) -> Option<Vec<f32>> {
        let x = Stream::push(&mut stream.input, frame.unsqueeze_dim(2), 3)?;
        let x = Stream::push(&mut stream.conv1, kernels::conv_relu(&self.conv1, x), 3)?;
        let x = Stream::push(&mut stream.conv2, kernels::conv_relu(&self.conv2, x), 2)?;
        let x = Stream::push(&mut stream.pool1, kernels::pool(&self.pool, x, 1), 5)?;
        let x = Stream::push(&mut stream.conv3, kernels::conv_relu(&self.conv3, x), 5)?;
        let x = kernels::pool(&self.pool, kernels::conv_relu(&self.conv4, x), 0);
        let x = Stream::push(&mut stream.conv4, x, 2)?;
        Some(
            self.fc_pairs(x)
                .into_data()
                .try_to_vec()
                .expect("trunk outputs are f32"),
        )
    }
}

/// The newest time steps of every layer of a [`CausalCnn3d`] in flight: what the next
/// frame's decision needs, and no more.
#[derive(Debug, Default, Clone)]
pub struct Stream {
    input: std::collections::VecDeque<Tensor<5>>,
    conv1: std::collections::VecDeque<Tensor<5>>,
    conv2: std::collections::VecDeque<Tensor<5>>,
    pool1: std::collections::VecDeque<Tensor<5>>,
    conv3: std::collections::VecDeque<Tensor<5>>,
    conv4: std::collections::VecDeque<Tensor<5>>,
}

impl Stream {
    /// Appends one time step `[1, channels, 1, h, w]` to a layer's window of `keep` steps;
    /// the window along time once it is full.
    fn push(
        window: &mut std::collections::VecDeque<Tensor<5>>,
        step: Tensor<5>,
        keep: usize,
    ) -> Option<Tensor<5>> {
        if window.len() == keep {
            window.pop_front();
        }
        window.push_back(step);
        (window.len() == keep).then(|| Tensor::cat(window.iter().cloned().collect(), 2))
    }
}

/// Max-pool 2×2×2 with stride 2 over `[batch, channels, time, height, width]`. An odd frame
/// count is padded at the old end by repeating the oldest frame, so every frame (the oldest
/// and the newest) reaches the output.
pub fn max_pool_2x2x2(pool: &MaxPool2d, x: Tensor<5>) -> Tensor<5> {
    let [b, c, t, h, w] = x.dims();
    let pairs = t.div_ceil(2);
    let x = if t % 2 == 1 {
        Tensor::cat(vec![x.clone().narrow(2, 0, 1), x], 2)
    } else {
        x
    };
    let x = pool.forward(x.reshape([b, c * 2 * pairs, h, w]));
    let [_, _, h2, w2] = x.dims();
    let x: Tensor<6> = x.reshape([b, c, pairs, 2, h2, w2]);
    x.max_dim(3).reshape([b, c, pairs, h2, w2])
}

/// The 3D-CNN's 2-D twin on the most recent frame: Conv2d 3×3 ×C twice, max-pool 2×2,
/// Conv2d 3×3 ×2C twice (C: [`ModelConfig::channels`]), max-pool 2×2, one fully connected
/// layer to 3 logits (or to [`ModelConfig::hidden`] units, then ReLU and a layer to 3 logits).
#[derive(Module, Debug)]
pub struct Cnn {
    conv1: Conv2d,
    conv2: Conv2d,
    conv3: Conv2d,
    conv4: Conv2d,
    pool: MaxPool2d,
    fc: Linear,
    heading: Option<Linear>,
    out: Option<Linear>,
    aim: Option<Linear>,
    relu: Relu,
}

impl Cnn {
    /// The trunk output ([`Net::trunk`]).
    ///
    /// # Shapes
    /// `[batch, 1, height, width]` → `[batch, 3 or hidden]` (only the last frame is read).
    pub fn forward(&self, frames: Tensor<4>, trace: &mut Trace) -> Tensor<2> {
        let t = frames.dims()[1];
        let x = frames.narrow(1, t - 1, 1);
        let x = kernels::conv2d_relu(&self.conv1, x);
        trace.note(&x);
        let x = kernels::conv2d_relu(&self.conv2, x);
        trace.note(&x);
        let x = self.pool_2x2(x);
        let x = kernels::conv2d_relu(&self.conv3, x);
        trace.note(&x);
        let x = kernels::conv2d_relu(&self.conv4, x);
        trace.note(&x);
        let x = self.pool_2x2(x);
        let batch = x.dims()[0];
        kernels::linear(&self.fc, x.reshape([batch as i32, -1]))
    }

    /// The 2×2 max-pool, by [`kernels::pool`] on one frame.
    fn pool_2x2(&self, x: Tensor<4>) -> Tensor<4> {
        kernels::pool(&self.pool, x.unsqueeze_dim(2), 0).squeeze_dim(2)
    }
}

/// Three fully connected layers of 100 with ReLU on the flattened latest frame, then 3 logits.
#[derive(Module, Debug)]
pub struct Dnn {
    fc1: Linear,
    fc2: Linear,
    fc3: Linear,
    out: Linear,
    heading: Option<Linear>,
    relu: Relu,
}

impl Dnn {
    /// # Shapes
    /// `[batch, 1, height, width]` → `[batch, 3]` (only the last frame is read).
    pub fn forward(&self, frames: Tensor<4>, trace: &mut Trace) -> Tensor<2> {
        let [batch, t, _, _] = frames.dims();
        let x = frames.narrow(1, t - 1, 1).reshape([batch as i32, -1]);
        let x = self.relu.forward(kernels::linear(&self.fc1, x));
        trace.note(&x);
        let x = self.relu.forward(kernels::linear(&self.fc2, x));
        trace.note(&x);
        let x = self.relu.forward(kernels::linear(&self.fc3, x));
        trace.note(&x);
        kernels::linear(&self.out, x)
    }
}
