//! Recursive-descent parser over the `*KEYWORD value... { ... }` structure of ASE.
//!
//! The parser reads the keywords the renderer uses into raw per-object records (`Raw*`) and skips
//! everything else: an unknown keyword's values up to the next keyword or brace, and an unknown
//! `{ ... }` block as a whole (unlike assimp, which scans into unknown blocks and so lets a
//! `*MESH` inside `*MESH_ANIMATION` replace the real mesh). Turning raw records into a
//! [`crate::scene::Scene`] happens in `assemble.rs`.

use std::collections::BTreeMap;
use std::path::Path;

use glam::{Vec2, Vec3};

use crate::error::{AseError, ErrorKind};
use crate::lexer::{Lexer, Token, TokenKind};
use crate::normals::NormalEntry;
use crate::scene::{FrameInfo, Material, UvTransform};

/// Deepest nesting of recursively parsed blocks (`*GROUP`, `*SUBMATERIAL`, `*MAP_GENERIC`).
const MAX_DEPTH: u32 = 64;
/// Shortest text one list entry can take (`*MESH_TVERT 0 0 0` is 17 bytes): declared counts larger
/// than the rest of the file divided by this are rejected before anything is allocated.
const MIN_ENTRY_BYTES: usize = 8;

/// Keywords that only occur at the top level (or in `*GROUP`); meeting one inside
/// `*MATERIAL_LIST` means the list was left unclosed (Blender "Ascii Scene Exporter v2.51").
const TOP_LEVEL_OBJECTS: &[&str] = &["GEOMOBJECT", "LIGHTOBJECT", "CAMERAOBJECT", "HELPEROBJECT", "SHAPEOBJECT", "GROUP"];

pub type Result<T> = std::result::Result<T, AseError>;

/// A `*MAP_*` block as written, with its `*MAP_GENERIC` children.
#[derive(Clone, Debug, Default)]
pub struct RawMap {
    pub class: String,
    pub bitmap: Option<String>,
    pub amount: f32,
    pub uv: UvTransform,
    pub line: u32,
    pub generics: Vec<RawMap>,
}

/// A `*MATERIAL` or `*SUBMATERIAL` block.
#[derive(Clone, Debug, Default)]
pub struct RawMaterial {
    pub material: Material,
    pub class: String,
    pub diffuse_map: Option<RawMap>,
    pub specular_map: Option<RawMap>,
    pub shine_map: Option<RawMap>,
    pub opacity_map: Option<RawMap>,
    pub bump_map: Option<RawMap>,
    pub subs: BTreeMap<u32, RawMaterial>,
    pub line: u32,
}

/// `*NODE_TM`: rows of the 4×3 matrix in 3ds Max's row-vector convention (`p_world = p · M`).
#[derive(Clone, Debug)]
pub struct NodeTm {
    pub name: String,
    pub rows: [Vec3; 4],
    pub scale: Vec3,
}

impl Default for NodeTm {
    fn default() -> Self {
        NodeTm { name: String::new(), rows: [Vec3::X, Vec3::Y, Vec3::Z, Vec3::ZERO], scale: Vec3::ONE }
    }
}

/// One `*MESH_FACE`.
#[derive(Clone, Copy, Debug, Default)]
pub struct RawFace {
    /// Vertex indices as written (checked against the vertex count in `assemble`).
    pub v: [u64; 3],
    /// Smoothing-group bit set (group g ↦ bit g−1); 0 = faceted.
    pub smoothing: u32,
    pub mtlid: u32,
    /// Line and column of each corner's vertex index, for messages.
    pub at: [(u32, u32); 3],
}

/// A `*MESH` block.
#[derive(Clone, Debug, Default)]
pub struct RawMesh {
    pub positions: Vec<Vec3>,
    pub faces: Vec<RawFace>,
    pub uvs: Vec<Vec2>,
    pub tfaces: Vec<Option<([u32; 3], u32)>>,
    pub normals: Vec<NormalEntry>,
}

/// Position or scale keys in ticks.
pub type TickKeys = Vec<(f32, Vec3)>;

/// A rotation key as written: time in ticks, 3ds Max axis and angle (relative to the previous
/// key), and tension, continuity, bias for TCB keys (0 otherwise).
#[derive(Clone, Copy, Debug, Default)]
pub struct RawRotKey {
    pub time: f32,
    pub axis: Vec3,
    pub angle: f32,
    pub tcb: [f32; 3],
}

/// A `*TM_ANIMATION` block.
#[derive(Clone, Debug, Default)]
pub struct RawAnimation {
    pub node_name: String,
    pub position: TickKeys,
    pub scale: TickKeys,
    pub rotation: Vec<RawRotKey>,
    /// The rotation keys came from a TCB or Bezier controller (interpolated as a spline).
    pub rotation_smooth: bool,
}

/// A `*GEOMOBJECT`, `*LIGHTOBJECT` or `*CAMERAOBJECT` node.
#[derive(Clone, Debug, Default)]
pub struct RawNode {
    pub name: String,
    pub parent: Option<String>,
    pub tm: Option<NodeTm>,
    pub animation: Option<RawAnimation>,
    pub line: u32,
}

#[derive(Clone, Debug, Default)]
pub struct RawGeom {
    pub node: RawNode,
    pub mesh: Option<RawMesh>,
    pub material_ref: Option<(u32, u32)>,
}

#[derive(Clone, Debug, Default)]
pub struct RawLight {
    pub node: RawNode,
    pub kind: String,
    /// Line of `*LIGHT_TYPE`.
    pub kind_line: u32,
    pub enabled: bool,
    pub color: Vec3,
    pub intensity: f32,
    pub hotspot: Option<f32>,
    pub falloff: Option<f32>,
}

#[derive(Clone, Debug, Default)]
pub struct RawCamera {
    pub node: RawNode,
    pub fov: Option<f32>,
}

/// Everything read from a file, before assembly.
#[derive(Clone, Debug, Default)]
pub struct RawScene {
    pub frames: FrameInfo,
    pub background: Vec3,
    pub materials: BTreeMap<u32, RawMaterial>,
    pub geoms: Vec<RawGeom>,
    pub lights: Vec<RawLight>,
    pub cameras: Vec<RawCamera>,
    /// `*HELPEROBJECT`s (dummies, bones): only nodes of the hierarchy.
    pub helpers: Vec<RawNode>,
    /// Top-level `*COMMENT` strings (they name the exporter).
    pub comments: Vec<String>,
    pub warnings: Vec<String>,
}

/// What a block handler did with a keyword.
enum Step {
    Done,
    Skip,
}

pub struct Parser<'a> {
    lx: Lexer<'a>,
    file: &'a Path,
    depth: u32,
    raw: RawScene,
    /// Whether a `*3DSMAX_ASCIIEXPORT` header or a known top-level block was met.
    recognised: bool,
}

/// Top-level keywords that make a file an ASE file: the header and the blocks of the format.
const ASE_TOP_LEVEL: &[&str] = &["3DSMAX_ASCIIEXPORT", "COMMENT", "SCENE", "MATERIAL_LIST"];

impl<'a> Parser<'a> {
    pub fn new(text: &'a str, file: &'a Path) -> Self {
        Parser { lx: Lexer::new(text), file, depth: 0, raw: RawScene::default(), recognised: false }
    }

    /// Parses the whole file.
    pub fn parse(mut self) -> Result<RawScene> {
        loop {
            let t = self.next()?;
            match t.kind {
                TokenKind::Eof if !self.recognised => {
                    // Text with none of the format's keywords (a password file, a UTF-16 file
                    // without its byte-order mark) is no scene, not an empty one.
                    let reason = "no *3DSMAX_ASCIIEXPORT header and no *SCENE, *MATERIAL_LIST, *GEOMOBJECT or other ASE block";
                    return Err(AseError::Parse {
                        file: self.file.to_path_buf(),
                        line: 1,
                        column: 1,
                        kind: ErrorKind::NotAse(reason.into()),
                    });
                }
                TokenKind::Eof => return Ok(self.raw),
                TokenKind::Close => return Err(self.error_at(t, ErrorKind::UnbalancedClose)),
                TokenKind::Open => self.skip_block(t)?,
                TokenKind::Word | TokenKind::Str => {}
                TokenKind::Keyword => {
                    if ASE_TOP_LEVEL.contains(&t.text) || TOP_LEVEL_OBJECTS.contains(&t.text) {
                        self.recognised = true;
                    }
                    if let Step::Skip = self.top_level(t)? {
                        self.skip_values()?;
                    }
                }
            }
        }
    }

    fn top_level(&mut self, t: Token<'a>) -> Result<Step> {
        match t.text {
            "SCENE" => self.scene()?,
            "MATERIAL_LIST" => self.material_list()?,
            "GEOMOBJECT" => {
                let g = self.geomobject(t)?;
                self.raw.geoms.push(g);
            }
            "LIGHTOBJECT" => {
                let l = self.lightobject(t)?;
                self.raw.lights.push(l);
            }
            "CAMERAOBJECT" => {
                let c = self.cameraobject(t)?;
                self.raw.cameras.push(c);
            }
            "COMMENT" if self.depth == 0 => {
                let c = self.string("comment")?;
                self.raw.comments.push(c);
            }
            "HELPEROBJECT" => {
                let mut node = RawNode { line: t.line, ..RawNode::default() };
                self.block(&[], |p, t| p.node_keyword(&mut node, t))?;
                self.raw.helpers.push(node);
            }
            "GROUP" => {
                // `*GROUP "name" { objects }`: groups are flattened.
                while matches!(self.peek()?.kind, TokenKind::Str | TokenKind::Word) {
                    self.next()?;
                }
                self.nested(|p| p.block(&[], |p, t| p.top_level(t)))?;
            }
            _ => return Ok(Step::Skip),
        }
        Ok(Step::Done)
    }

    // ---- token plumbing ------------------------------------------------------------------

    fn lex_error(&self, (kind, line, column): (ErrorKind, u32, u32)) -> AseError {
        AseError::Parse { file: self.file.to_path_buf(), line, column, kind }
    }

    pub fn error_at(&self, t: Token<'_>, kind: ErrorKind) -> AseError {
        AseError::Parse { file: self.file.to_path_buf(), line: t.line, column: t.column, kind }
    }

    fn warn(&mut self, line: u32, message: impl std::fmt::Display) {
        let w = format!("{}:{line}: {message}", self.file.display());
        self.raw.warnings.push(w);
    }

    fn next(&mut self) -> Result<Token<'a>> {
        self.lx.next_token().map_err(|e| self.lex_error(e))
    }

    fn peek(&mut self) -> Result<Token<'a>> {
        self.lx.peek().map_err(|e| self.lex_error(e))
    }

    fn describe(t: Token<'_>) -> String {
        match t.kind {
            TokenKind::Keyword => format!("*{}", t.text),
            TokenKind::Word => format!("'{}'", t.text),
            TokenKind::Str => format!("\"{}\"", t.text),
            TokenKind::Open => "'{'".into(),
            TokenKind::Close => "'}'".into(),
            TokenKind::Eof => "the end of the file".into(),
        }
    }

    fn unexpected(&self, t: Token<'_>, expected: &str) -> AseError {
        if t.kind == TokenKind::Eof {
            self.error_at(t, ErrorKind::UnexpectedEof { expected: expected.into() })
        } else {
            self.error_at(t, ErrorKind::Expected { expected: expected.into(), found: Self::describe(t) })
        }
    }

    /// Runs `f` one nesting level deeper, refusing absurd nesting instead of overflowing the stack.
    fn nested<T>(&mut self, f: impl FnOnce(&mut Self) -> Result<T>) -> Result<T> {
        if self.depth >= MAX_DEPTH {
            let t = self.peek()?;
            return Err(self.unexpected(t, &format!("at most {MAX_DEPTH} nested blocks")));
        }
        self.depth += 1;
        let r = f(self);
        self.depth -= 1;
        r
    }

    /// Skips the values of an unknown keyword: words and strings, then a `{ ... }` block if one
    /// follows.
    fn skip_values(&mut self) -> Result<()> {
        loop {
            let t = self.peek()?;
            match t.kind {
                TokenKind::Word | TokenKind::Str => {
                    self.next()?;
                }
                TokenKind::Open => {
                    self.next()?;
                    return self.skip_block(t);
                }
                _ => return Ok(()),
            }
        }
    }

    /// Skips to the `}` matching the already consumed `open`.
    fn skip_block(&mut self, open: Token<'_>) -> Result<()> {
        let mut depth = 1u32;
        loop {
            let t = self.next()?;
            match t.kind {
                TokenKind::Open => depth += 1,
                TokenKind::Close => {
                    depth -= 1;
                    if depth == 0 {
                        return Ok(());
                    }
                }
                TokenKind::Eof => return Err(self.error_at(t, ErrorKind::UnclosedBlock { open_line: open.line })),
                _ => {}
            }
        }
    }

    /// Parses `{ ... }`, handing each keyword to `f`; keywords `f` does not know are skipped.
    /// A keyword in `stop` ends the block early without being consumed (recovery for a missing
    /// `}`); returns the token that stopped it.
    fn block(&mut self, stop: &[&str], mut f: impl FnMut(&mut Self, Token<'a>) -> Result<Step>) -> Result<Option<Token<'a>>> {
        let open = self.next()?;
        if open.kind != TokenKind::Open {
            return Err(self.unexpected(open, "'{'"));
        }
        loop {
            let t = self.peek()?;
            match t.kind {
                TokenKind::Close => {
                    self.next()?;
                    return Ok(None);
                }
                TokenKind::Eof => return Err(self.error_at(t, ErrorKind::UnclosedBlock { open_line: open.line })),
                TokenKind::Open => {
                    self.next()?;
                    self.skip_block(t)?;
                }
                TokenKind::Word | TokenKind::Str => {
                    self.next()?;
                }
                TokenKind::Keyword => {
                    if stop.contains(&t.text) {
                        return Ok(Some(t));
                    }
                    self.next()?;
                    if let Step::Skip = f(self, t)? {
                        self.skip_values()?;
                    }
                }
            }
        }
    }

    fn word(&mut self, what: &str) -> Result<Token<'a>> {
        let t = self.next()?;
        if t.kind == TokenKind::Word { Ok(t) } else { Err(self.unexpected(t, what)) }
    }

    fn float(&mut self, what: &'static str) -> Result<f32> {
        let t = self.word(what)?;
        let v = self.parse_float(t, what)?;
        if v.is_finite() { Ok(v) } else { Err(self.error_at(t, ErrorKind::NonFinite { text: t.text.into(), what })) }
    }

    fn parse_float(&self, t: Token<'_>, what: &'static str) -> Result<f32> {
        t.text.parse::<f32>().map_err(|_| self.error_at(t, ErrorKind::BadNumber { text: t.text.into(), what }))
    }

    fn vec3(&mut self, what: &'static str) -> Result<Vec3> {
        Ok(Vec3::new(self.float(what)?, self.float(what)?, self.float(what)?))
    }

    /// A non-negative integer; a trailing `:` (face index `0:`) is ignored, and an integral
    /// decimal (`1.0000`) is accepted.
    fn index(&mut self, what: &'static str) -> Result<(u64, Token<'a>)> {
        let t = self.word(what)?;
        Ok((self.parse_index(t, what)?, t))
    }

    fn parse_index(&self, t: Token<'_>, what: &'static str) -> Result<u64> {
        let s = t.text.strip_suffix(':').unwrap_or(t.text);
        if let Ok(v) = s.parse::<u64>() {
            return Ok(v);
        }
        match s.parse::<f64>() {
            Ok(f) if f >= 0.0 && f.fract() == 0.0 && f < 4.0e9 => Ok(f as u64),
            _ => Err(self.error_at(t, ErrorKind::BadNumber { text: t.text.into(), what })),
        }
    }

    fn int(&mut self, what: &'static str) -> Result<i64> {
        let t = self.word(what)?;
        if let Ok(v) = t.text.parse::<i64>() {
            return Ok(v);
        }
        match t.text.parse::<f64>() {
            Ok(f) if f.is_finite() && f.fract() == 0.0 && f.abs() < 4.0e9 => Ok(f as i64),
            _ => Err(self.error_at(t, ErrorKind::BadNumber { text: t.text.into(), what })),
        }
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let t = self.next()?;
        match t.kind {
            TokenKind::Str | TokenKind::Word => Ok(t.text.to_string()),
            _ => Err(self.unexpected(t, what)),
        }
    }

    /// A declared count, bounded by what the rest of the file can hold.
    fn count(&mut self, kw: Token<'_>) -> Result<usize> {
        let (n, t) = self.index("count")?;
        if n as u128 * MIN_ENTRY_BYTES as u128 > self.lx.remaining_len() as u128 {
            return Err(self.error_at(t, ErrorKind::CountTooLarge { keyword: kw.text.into(), count: n }));
        }
        Ok(n as usize)
    }

    /// Consumes the words that follow on `line` (optional trailing values).
    fn rest_of_line(&mut self, line: u32) -> Result<Vec<Token<'a>>> {
        let mut out = Vec::new();
        loop {
            let t = self.peek()?;
            if t.kind != TokenKind::Word || t.line != line {
                return Ok(out);
            }
            out.push(self.next()?);
        }
    }

    // ---- *SCENE ----------------------------------------------------------------------------

    fn scene(&mut self) -> Result<()> {
        let mut frames = self.raw.frames;
        let mut background = self.raw.background;
        self.block(&[], |p, t| {
            match t.text {
                "SCENE_FIRSTFRAME" => frames.first = p.frame_number(t)?,
                "SCENE_LASTFRAME" => frames.last = p.frame_number(t)?,
                "SCENE_FRAMESPEED" => {
                    let s = p.float("frame speed")?;
                    if s > 0.0 {
                        frames.speed = s;
                    } else {
                        p.warn(t.line, format_args!("*SCENE_FRAMESPEED {s} is not positive; using {}", frames.speed));
                    }
                }
                "SCENE_TICKSPERFRAME" => {
                    let n = p.int("ticks per frame")?;
                    if n > 0 && n <= u32::MAX as i64 {
                        frames.ticks_per_frame = n as u32;
                    } else {
                        p.warn(
                            t.line,
                            format_args!("*SCENE_TICKSPERFRAME {n} is not positive; using {}", frames.ticks_per_frame),
                        );
                    }
                }
                "SCENE_BACKGROUND_STATIC" => background = p.vec3("colour")?,
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        if frames.last < frames.first {
            self.warn(
                0,
                format_args!("*SCENE_LASTFRAME {} is before *SCENE_FIRSTFRAME {}; using one frame", frames.last, frames.first),
            );
            frames.last = frames.first;
        }
        self.raw.frames = frames;
        self.raw.background = background;
        Ok(())
    }

    fn frame_number(&mut self, t: Token<'_>) -> Result<u32> {
        let n = self.int("frame number")?;
        if n < 0 {
            self.warn(t.line, format_args!("negative frame number {n} clamped to 0"));
        }
        Ok(n.clamp(0, u32::MAX as i64) as u32)
    }

    // ---- *MATERIAL_LIST ----------------------------------------------------------------------

    fn material_list(&mut self) -> Result<()> {
        let open_line = self.peek()?.line;
        let mut declared: Option<usize> = None;
        let mut materials = BTreeMap::new();
        let stopped = self.block(TOP_LEVEL_OBJECTS, |p, t| {
            match t.text {
                "MATERIAL_COUNT" => declared = Some(p.count(t)?),
                "MATERIAL" => {
                    let (i, it) = p.index("material index")?;
                    if let Some(n) = declared
                        && i >= n as u64
                    {
                        return Err(
                            p.error_at(it, ErrorKind::IndexOutOfRange { keyword: "MATERIAL".into(), index: i, count: n as u64 })
                        );
                    }
                    let m = p.nested(|p| p.material(t.line))?;
                    materials.insert(i as u32, m);
                }
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        if let Some(t) = stopped {
            self.warn(
                t.line,
                format_args!(
                    "*MATERIAL_LIST opened at line {open_line} is not closed before *{}; treating it as closed there \
                     (a known Blender 'Ascii Scene Exporter v2.51' bug)",
                    t.text
                ),
            );
        }
        self.raw.materials.extend(materials);
        Ok(())
    }

    fn material(&mut self, line: u32) -> Result<RawMaterial> {
        let mut m = RawMaterial { line, ..RawMaterial::default() };
        self.block(&[], |p, t| {
            match t.text {
                "MATERIAL_NAME" => m.material.name = p.string("material name")?,
                "MATERIAL_CLASS" => m.class = p.string("material class")?,
                "MATERIAL_DIFFUSE" => m.material.diffuse = p.vec3("colour")?,
                "MATERIAL_SPECULAR" => m.material.specular = p.vec3("colour")?,
                "MATERIAL_SHINE" => m.material.shine = p.float("shine")?,
                "MATERIAL_SHINESTRENGTH" => m.material.shine_strength = p.float("shine strength")?,
                "MATERIAL_TRANSPARENCY" => m.material.transparency = p.float("transparency")?,
                "MAP_DIFFUSE" => m.diffuse_map = Some(p.nested(|p| p.map(t.line))?),
                "MAP_SPECULAR" => m.specular_map = Some(p.nested(|p| p.map(t.line))?),
                "MAP_SHINE" => m.shine_map = Some(p.nested(|p| p.map(t.line))?),
                "MAP_OPACITY" => m.opacity_map = Some(p.nested(|p| p.map(t.line))?),
                "MAP_BUMP" => m.bump_map = Some(p.nested(|p| p.map(t.line))?),
                "SUBMATERIAL" => {
                    let (j, _) = p.index("submaterial index")?;
                    let sub = p.nested(|p| p.material(t.line))?;
                    m.subs.insert(j.min(u32::MAX as u64) as u32, sub);
                }
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        Ok(m)
    }

    fn map(&mut self, line: u32) -> Result<RawMap> {
        let mut m = RawMap { amount: 1.0, line, ..RawMap::default() };
        self.block(&[], |p, t| {
            match t.text {
                "MAP_CLASS" => m.class = p.string("map class")?,
                "BITMAP" => m.bitmap = Some(p.string("bitmap path")?),
                "MAP_AMOUNT" => m.amount = p.float("map amount")?,
                "UVW_U_OFFSET" => m.uv.offset.x = p.float("UV offset")?,
                "UVW_V_OFFSET" => m.uv.offset.y = p.float("UV offset")?,
                "UVW_U_TILING" => m.uv.tiling.x = p.float("UV tiling")?,
                "UVW_V_TILING" => m.uv.tiling.y = p.float("UV tiling")?,
                "UVW_ANGLE" => m.uv.angle = p.float("UV angle")?,
                "MAP_GENERIC" => {
                    let g = p.nested(|p| p.map(t.line))?;
                    m.generics.push(g);
                }
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        Ok(m)
    }

    // ---- nodes ---------------------------------------------------------------------------------

    /// Handles the keywords every node has; `Skip` for the others.
    fn node_keyword(&mut self, node: &mut RawNode, t: Token<'a>) -> Result<Step> {
        match t.text {
            "NODE_NAME" => node.name = self.string("node name")?,
            "NODE_PARENT" => node.parent = Some(self.string("parent name")?),
            "NODE_TM" => {
                let tm = self.node_tm()?;
                // Targeted cameras and lights have a second NODE_TM named "<name>.Target".
                if node.tm.is_none() && !tm.name.ends_with(".Target") {
                    node.tm = Some(tm);
                }
            }
            "TM_ANIMATION" => {
                let a = self.tm_animation()?;
                if node.animation.is_none() && !a.node_name.ends_with(".Target") {
                    node.animation = Some(a);
                }
            }
            _ => return Ok(Step::Skip),
        }
        Ok(Step::Done)
    }

    fn node_tm(&mut self) -> Result<NodeTm> {
        let mut tm = NodeTm::default();
        self.block(&[], |p, t| {
            match t.text {
                "NODE_NAME" => tm.name = p.string("node name")?,
                "TM_ROW0" => tm.rows[0] = p.vec3("matrix row")?,
                "TM_ROW1" => tm.rows[1] = p.vec3("matrix row")?,
                "TM_ROW2" => tm.rows[2] = p.vec3("matrix row")?,
                "TM_ROW3" => tm.rows[3] = p.vec3("matrix row")?,
                "TM_SCALE" => tm.scale = p.vec3("scale")?,
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        Ok(tm)
    }

    fn tm_animation(&mut self) -> Result<RawAnimation> {
        let mut a = RawAnimation::default();
        self.block(&[], |p, t| {
            match t.text {
                "NODE_NAME" => a.node_name = p.string("node name")?,
                "CONTROL_POS_TRACK" => a.position = p.keys(&["CONTROL_POS_SAMPLE"])?,
                "CONTROL_POS_LINEAR" => a.position = p.keys(&["CONTROL_POS_KEY"])?,
                "CONTROL_POS_TCB" => a.position = p.keys(&["CONTROL_TCB_POS_KEY"])?,
                "CONTROL_POS_BEZIER" => a.position = p.keys(&["CONTROL_BEZIER_POS_KEY"])?,
                "CONTROL_SCALE_TRACK" => a.scale = p.keys(&["CONTROL_SCALE_SAMPLE"])?,
                "CONTROL_SCALE_LINEAR" => a.scale = p.keys(&["CONTROL_SCALE_KEY"])?,
                "CONTROL_SCALE_TCB" => a.scale = p.keys(&["CONTROL_TCB_SCALE_KEY"])?,
                "CONTROL_SCALE_BEZIER" => a.scale = p.keys(&["CONTROL_BEZIER_SCALE_KEY"])?,
                "CONTROL_ROT_TRACK" => a.rotation = p.rotation_keys("CONTROL_ROT_SAMPLE", false)?,
                "CONTROL_ROT_LINEAR" => a.rotation = p.rotation_keys("CONTROL_ROT_KEY", false)?,
                "CONTROL_ROT_TCB" => {
                    a.rotation = p.rotation_keys("CONTROL_TCB_ROT_KEY", true)?;
                    a.rotation_smooth = true;
                }
                "CONTROL_ROT_BEZIER" => {
                    a.rotation = p.rotation_keys("CONTROL_BEZIER_ROT_KEY", false)?;
                    a.rotation_smooth = true;
                }
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        Ok(a)
    }

    /// A key block: each key is `time x y z` followed by values that are not used (TCB
    /// parameters, Bezier tangents, the scale axis), skipped as stray words.
    fn keys(&mut self, key_keywords: &[&str]) -> Result<TickKeys> {
        let mut keys = Vec::new();
        self.block(&[], |p, t| {
            if !key_keywords.contains(&t.text) {
                return Ok(Step::Skip);
            }
            let time = p.float("key time in ticks")?;
            let v = p.vec3("key value")?;
            keys.push((time, v));
            Ok(Step::Done)
        })?;
        Ok(keys)
    }

    /// A rotation key block: `time ax ay az angle`, then for TCB keys `tension continuity bias
    /// easeIn easeOut` on the same line (missing ones are 0; the eases are not used).
    fn rotation_keys(&mut self, key_keyword: &str, tcb: bool) -> Result<Vec<RawRotKey>> {
        let mut keys = Vec::new();
        self.block(&[], |p, t| {
            if t.text != key_keyword {
                return Ok(Step::Skip);
            }
            let time = p.float("key time in ticks")?;
            let axis = p.vec3("rotation axis")?;
            let angle = p.float("rotation angle")?;
            let mut params = [0.0f32; 3];
            if tcb {
                for (slot, w) in params.iter_mut().zip(p.rest_of_line(t.line)?) {
                    *slot = p.parse_float(w, "TCB parameter")?;
                }
            }
            keys.push(RawRotKey { time, axis, angle, tcb: params.map(|x| if x.is_finite() { x } else { 0.0 }) });
            Ok(Step::Done)
        })?;
        Ok(keys)
    }

    fn geomobject(&mut self, open: Token<'_>) -> Result<RawGeom> {
        let mut g = RawGeom { node: RawNode { line: open.line, ..RawNode::default() }, ..RawGeom::default() };
        self.block(&[], |p, t| {
            match t.text {
                "MESH" => g.mesh = Some(p.mesh()?),
                "MATERIAL_REF" => {
                    let (i, _) = p.index("material index")?;
                    g.material_ref = Some((i.min(u32::MAX as u64) as u32, t.line));
                }
                _ => return p.node_keyword(&mut g.node, t),
            }
            Ok(Step::Done)
        })?;
        Ok(g)
    }

    fn lightobject(&mut self, open: Token<'_>) -> Result<RawLight> {
        let mut l = RawLight {
            node: RawNode { line: open.line, ..RawNode::default() },
            enabled: true,
            color: Vec3::ONE,
            intensity: 1.0,
            ..RawLight::default()
        };
        self.block(&[], |p, t| {
            match t.text {
                // A Target Direct light writes `*LIGHT_TYPE` with no value (3ds Max SDK sample).
                "LIGHT_TYPE" => {
                    l.kind = p.rest_of_line(t.line)?.first().map(|w| w.text.to_string()).unwrap_or_default();
                    l.kind_line = t.line;
                }
                "LIGHT_USELIGHT" => l.enabled = p.int("0 or 1")? != 0,
                "LIGHT_SETTINGS" => p.light_settings(&mut l)?,
                _ => return p.node_keyword(&mut l.node, t),
            }
            Ok(Step::Done)
        })?;
        Ok(l)
    }

    fn light_settings(&mut self, l: &mut RawLight) -> Result<()> {
        self.block(&[], |p, t| {
            match t.text {
                "LIGHT_COLOR" => l.color = p.vec3("colour")?,
                "LIGHT_INTENS" | "LIGHT_INTENSITY" => l.intensity = p.float("intensity")?,
                "LIGHT_HOTSPOT" => l.hotspot = Some(p.float("hotspot")?),
                "LIGHT_FALLOFF" => l.falloff = Some(p.float("falloff")?),
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        Ok(())
    }

    fn cameraobject(&mut self, open: Token<'_>) -> Result<RawCamera> {
        let mut c = RawCamera { node: RawNode { line: open.line, ..RawNode::default() }, fov: None };
        self.block(&[], |p, t| {
            match t.text {
                "CAMERA_SETTINGS" => {
                    let mut fov = None;
                    p.block(&[], |p, t| {
                        if t.text == "CAMERA_FOV" {
                            fov = Some(p.float("field of view")?);
                            return Ok(Step::Done);
                        }
                        Ok(Step::Skip)
                    })?;
                    if c.fov.is_none() {
                        c.fov = fov;
                    }
                }
                _ => return p.node_keyword(&mut c.node, t),
            }
            Ok(Step::Done)
        })?;
        Ok(c)
    }

    // ---- *MESH -------------------------------------------------------------------------------

    fn mesh(&mut self) -> Result<RawMesh> {
        let mut m = RawMesh::default();
        let mut n_v: Option<usize> = None;
        let mut n_f: Option<usize> = None;
        let mut n_t: Option<usize> = None;
        let mut n_tf: Option<usize> = None;
        let mut nan_uvs = 0usize;
        let mut nan_line = 0;
        self.block(&[], |p, t| {
            match t.text {
                "MESH_NUMVERTEX" => n_v = Some(p.count(t)?),
                "MESH_NUMFACES" => n_f = Some(p.count(t)?),
                "MESH_NUMTVERTEX" => n_t = Some(p.count(t)?),
                "MESH_NUMTVFACES" => n_tf = Some(p.count(t)?),
                "MESH_VERTEX_LIST" => {
                    let n = p.declared(t, n_v, "MESH_NUMVERTEX")?;
                    m.positions = p.indexed_list(t, "MESH_VERTEX", "MESH_NUMVERTEX", n, |p| p.vec3("vertex coordinate"))?;
                }
                "MESH_FACE_LIST" => {
                    let n = p.declared(t, n_f, "MESH_NUMFACES")?;
                    m.faces = p.indexed_list(t, "MESH_FACE", "MESH_NUMFACES", n, |p| p.face())?;
                }
                "MESH_TVERTLIST" => {
                    let n = p.declared(t, n_t, "MESH_NUMTVERTEX")?;
                    m.uvs = p.indexed_list(t, "MESH_TVERT", "MESH_NUMTVERTEX", n, |p| {
                        // `u v w`; w (0 in Max, 1 in Q3Map2) is not used. Q3Map2 can write `nan`.
                        let mut uv = [0.0f32; 2];
                        for c in &mut uv {
                            let w = p.word("texture coordinate")?;
                            let v = p.parse_float(w, "texture coordinate")?;
                            if v.is_finite() {
                                *c = v;
                            } else {
                                nan_uvs += 1;
                                nan_line = w.line;
                            }
                        }
                        Ok(Vec2::from(uv))
                    })?;
                }
                "MESH_TFACELIST" => {
                    let n = p.declared(t, n_tf, "MESH_NUMTVFACES")?;
                    m.tfaces = p.indexed_list(t, "MESH_TFACE", "MESH_NUMTVFACES", n, |p| {
                        let (a, at) = p.index("texture vertex index")?;
                        let (b, _) = p.index("texture vertex index")?;
                        let (c, _) = p.index("texture vertex index")?;
                        let clamp = |x: u64| x.min(u32::MAX as u64) as u32;
                        Ok(Some(([clamp(a), clamp(b), clamp(c)], at.line)))
                    })?;
                }
                "MESH_NORMALS" => p.normals(&mut m.normals)?,
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        if nan_uvs > 0 {
            self.warn(nan_line, format_args!("{nan_uvs} non-finite texture coordinates (e.g. 'nan' from Q3Map2) replaced by 0"));
        }
        Ok(m)
    }

    fn declared(&self, list: Token<'_>, n: Option<usize>, count_keyword: &str) -> Result<usize> {
        n.ok_or_else(|| {
            self.error_at(list, ErrorKind::MissingCount { list: list.text.into(), count_keyword: count_keyword.into() })
        })
    }

    /// A list block of `*ENTRY i values...` lines with `i` below the declared count `n`, each
    /// index given once, exactly `n` entries. Storage grows with the entries actually read (the
    /// preallocation is capped), so a false count cannot make the parser allocate for it.
    /// Entries in index order (what every exporter writes) are pushed directly; others are kept
    /// aside with their position and placed at the end.
    fn indexed_list<T: Clone + Default>(
        &mut self,
        list: Token<'_>,
        entry: &str,
        count_keyword: &str,
        n: usize,
        mut read: impl FnMut(&mut Self) -> Result<T>,
    ) -> Result<Vec<T>> {
        const PREALLOCATE_AT_MOST: usize = 1 << 12;
        let wrong_count = |found: usize| ErrorKind::WrongCount {
            list: list.text.into(),
            count_keyword: count_keyword.into(),
            declared: n as u64,
            found: found as u64,
        };
        let mut in_order: Vec<T> = Vec::with_capacity(n.min(PREALLOCATE_AT_MOST));
        let mut scattered: Vec<(u32, u32, u32, T)> = Vec::new();
        let open = self.peek()?;
        self.block(&[], |p, t| {
            if t.text != entry {
                return Ok(Step::Skip);
            }
            let (i, it) = p.index("list index")?;
            if i >= n as u64 {
                return Err(p.error_at(it, ErrorKind::IndexOutOfRange { keyword: entry.into(), index: i, count: n as u64 }));
            }
            if in_order.len() + scattered.len() == n {
                return Err(p.error_at(t, wrong_count(n + 1)));
            }
            let v = read(p)?;
            if scattered.is_empty() && i as usize == in_order.len() {
                in_order.push(v);
            } else {
                scattered.push((i as u32, it.line, it.column, v));
            }
            Ok(Step::Done)
        })?;
        let found = in_order.len() + scattered.len();
        if found != n {
            return Err(self.error_at(open, wrong_count(found)));
        }
        if scattered.is_empty() {
            return Ok(in_order);
        }
        let prefix = in_order.len();
        let mut seen = vec![false; n];
        seen[..prefix].fill(true);
        in_order.resize(n, T::default());
        for (i, line, column, v) in scattered {
            if std::mem::replace(&mut seen[i as usize], true) {
                let kind = ErrorKind::Expected { expected: format!("a new *{entry} index"), found: format!("{i} again") };
                return Err(AseError::Parse { file: self.file.to_path_buf(), line, column, kind });
            }
            in_order[i as usize] = v;
        }
        Ok(in_order)
    }

    /// `*MESH_FACE i: A: a B: b C: c [AB: x BC: y CA: z] [*MESH_SMOOTHING g,h,...] [*MESH_MTLID m]`.
    /// Variants: no colon after `i` (Q3Map2), no edge flags, no or empty smoothing (DarkRadiant,
    /// 3ds Max), and `A:5` written without a space.
    fn face(&mut self) -> Result<RawFace> {
        let mut f = RawFace::default();
        let mut have = [false; 3];
        loop {
            let t = self.peek()?;
            match t.kind {
                TokenKind::Word => {
                    self.next()?;
                    let (label, inline) = match t.text.split_once(':') {
                        Some((l, v)) => (l, v),
                        None => (t.text, ""),
                    };
                    let corner = match label {
                        "A" => Some(0),
                        "B" => Some(1),
                        "C" => Some(2),
                        _ => None,
                    };
                    let value = if inline.is_empty() && t.text.ends_with(':') {
                        let w = self.word("a value after the face label")?;
                        Some((w, w.text))
                    } else if !inline.is_empty() {
                        Some((t, inline))
                    } else {
                        None
                    };
                    if let (Some(k), Some((vt, text))) = (corner, value) {
                        let v = text
                            .parse::<u64>()
                            .map_err(|_| self.error_at(vt, ErrorKind::BadNumber { text: text.into(), what: "vertex index" }))?;
                        f.v[k] = v;
                        f.at[k] = (vt.line, vt.column + (vt.text.len() - text.len()) as u32);
                        have[k] = true;
                    }
                }
                TokenKind::Keyword if t.text == "MESH_SMOOTHING" => {
                    self.next()?;
                    for w in self.rest_of_line(t.line)? {
                        for g in w.text.split(',').filter(|s| !s.is_empty()) {
                            let g: u32 = g.parse().map_err(|_| {
                                self.error_at(w, ErrorKind::BadNumber { text: w.text.into(), what: "smoothing group" })
                            })?;
                            if (1..=32).contains(&g) {
                                f.smoothing |= 1 << (g - 1);
                            }
                        }
                    }
                }
                TokenKind::Keyword if t.text == "MESH_MTLID" => {
                    self.next()?;
                    let (m, _) = self.index("material id")?;
                    f.mtlid = m.min(u32::MAX as u64) as u32;
                }
                _ => break,
            }
        }
        if have != [true; 3] {
            let t = self.peek()?;
            return Err(self.unexpected(t, "the face's 'A:', 'B:' and 'C:' vertex indices"));
        }
        Ok(f)
    }

    fn normals(&mut self, out: &mut Vec<NormalEntry>) -> Result<()> {
        self.block(&[], |p, t| {
            match t.text {
                "MESH_FACENORMAL" => {
                    let (i, _) = p.index("face index")?;
                    let n = p.vec3("normal")?;
                    out.push(NormalEntry::Face { face: i.min(u32::MAX as u64) as u32, normal: n });
                }
                "MESH_VERTEXNORMAL" => {
                    let (i, _) = p.index("vertex index")?;
                    let n = p.vec3("normal")?;
                    out.push(NormalEntry::Vertex { vertex: i.min(u32::MAX as u64) as u32, normal: n });
                }
                _ => return Ok(Step::Skip),
            }
            Ok(Step::Done)
        })?;
        Ok(())
    }
}
