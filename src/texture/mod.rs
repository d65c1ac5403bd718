//! Textures: pbrt-v4's float and spectrum textures of classes `constant`,
//! `scale`, `mix`, `checkerboard` and `imagemap`, evaluated at shading
//! points from the surface `(u, v)` and position.
//!
//! Textures live in one [`Textures`] store per scene and refer to each other
//! (and materials refer to them) by index, so materials stay `Copy` and a
//! texture can only refer to textures defined before it (no cycles).
//! Evaluation has no ray differentials: image lookups are point or bilinear
//! at the finest level, and the checkerboard is not antialiased.

mod image;

use std::fmt;
use std::sync::Arc;

pub use image::{srgb_decode, Encoding, Filter, TexImage, WrapMode};

use crate::math::{Mat4, Vec2, Vec3};
use crate::spectrum::Rgb;

/// Where a texture is evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexCtx {
    /// World-space position (for 3D textures).
    pub p: Vec3,
    /// Surface coordinates.
    pub uv: Vec2,
}

/// A texture-valued parameter: a constant, or a texture of the store.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Param<T> {
    /// A constant value (no texture).
    Const(T),
    /// Index into [`Textures::float`] or [`Textures::spectrum`].
    Tex(u32),
}

/// A float-valued parameter (roughness, amount, …).
pub type FloatParam = Param<f32>;
/// A spectrum-valued parameter (reflectance, …).
pub type SpectrumParam = Param<Rgb>;

impl<T: Copy> Param<T> {
    /// The constant, if this is not textured.
    #[inline]
    pub fn constant(&self) -> Option<T> {
        match *self {
            Param::Const(v) => Some(v),
            Param::Tex(_) => None,
        }
    }
}

/// pbrt's `"uv"` texture mapping: `s = uscale u + udelta`, `t = vscale v + vdelta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvMapping {
    /// `uscale`.
    pub su: f32,
    /// `vscale`.
    pub sv: f32,
    /// `udelta`.
    pub du: f32,
    /// `vdelta`.
    pub dv: f32,
}

impl Default for UvMapping {
    fn default() -> Self {
        UvMapping { su: 1.0, sv: 1.0, du: 0.0, dv: 0.0 }
    }
}

impl UvMapping {
    /// Texture coordinates `(s, t)` of a shading point.
    #[inline]
    pub fn map(&self, uv: Vec2) -> Vec2 {
        Vec2::new(self.su * uv.x + self.du, self.sv * uv.y + self.dv)
    }
}

/// How a checkerboard finds its cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CheckerMapping {
    /// `dimension 2`: cells of the uv mapping.
    D2(UvMapping),
    /// `dimension 3`: unit cells in texture space (`texture_from_world` is
    /// the inverse of the CTM at the `Texture` directive).
    D3(Mat4),
}

impl CheckerMapping {
    /// 0 on cells of `tex1` (even sum of cell indices), 1 on cells of `tex2`.
    #[inline]
    pub fn weight(&self, ctx: &TexCtx) -> f32 {
        let sum = match self {
            CheckerMapping::D2(m) => {
                let st = m.map(ctx.uv);
                st.x.floor() as i64 + st.y.floor() as i64
            }
            CheckerMapping::D3(m) => {
                let p = m.transform_point3(ctx.p);
                p.x.floor() as i64 + p.y.floor() as i64 + p.z.floor() as i64
            }
        };
        (sum & 1) as f32
    }
}

/// pbrt `imagemap`: an image looked up through a uv mapping, times `scale`,
/// optionally inverted (`1 − v`), clamped at zero.
#[derive(Clone, PartialEq)]
pub struct ImageMap {
    /// Texture coordinates.
    pub mapping: UvMapping,
    /// The image (shared by every texture that names the same file and encoding).
    pub image: Arc<TexImage>,
    /// Reconstruction filter.
    pub filter: Filter,
    /// Wrap mode.
    pub wrap: WrapMode,
    /// `scale`.
    pub scale: f32,
    /// `invert`.
    pub invert: bool,
}

impl fmt::Debug for ImageMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ImageMap")
            .field("file", &self.image.path)
            .field("size", &(self.image.width, self.image.height))
            .field("mapping", &self.mapping)
            .field("filter", &self.filter)
            .field("wrap", &self.wrap)
            .field("scale", &self.scale)
            .field("invert", &self.invert)
            .finish()
    }
}

impl ImageMap {
    /// The RGB value at `ctx` (pbrt flips `t`: image row 0 is at `v = 1`).
    #[inline]
    pub fn eval(&self, ctx: &TexCtx) -> Rgb {
        let st = self.mapping.map(ctx.uv);
        let c = self.image.lookup(st.x, 1.0 - st.y, self.filter, self.wrap) * self.scale;
        let c = if self.invert { Rgb::ONE - c } else { c };
        Rgb::new(c.r.max(0.0), c.g.max(0.0), c.b.max(0.0))
    }
}

/// One texture of values `T` (`f32` or [`Rgb`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Texture<T> {
    /// `constant` (`value`).
    Constant(T),
    /// `scale`: `tex * scale`.
    Scale {
        /// `tex`.
        tex: Param<T>,
        /// `scale`.
        scale: FloatParam,
    },
    /// `mix`: `(1 − amount) tex1 + amount tex2`.
    Mix {
        /// `tex1`.
        tex1: Param<T>,
        /// `tex2`.
        tex2: Param<T>,
        /// `amount`.
        amount: FloatParam,
    },
    /// `checkerboard`: `tex1` and `tex2` on alternate cells.
    Checkerboard {
        /// Cell lookup.
        mapping: CheckerMapping,
        /// `tex1`.
        tex1: Param<T>,
        /// `tex2`.
        tex2: Param<T>,
    },
    /// `imagemap` (a float texture reads the first channel).
    Image(ImageMap),
}

impl<T> Texture<T> {
    /// pbrt class name.
    pub fn class_name(&self) -> &'static str {
        match self {
            Texture::Constant(_) => "constant",
            Texture::Scale { .. } => "scale",
            Texture::Mix { .. } => "mix",
            Texture::Checkerboard { .. } => "checkerboard",
            Texture::Image(_) => "imagemap",
        }
    }
}

/// A texture with the name it was declared under.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedTexture<T> {
    /// `Texture "name"`.
    pub name: String,
    /// The texture.
    pub texture: Texture<T>,
}

/// Every texture of a scene (pbrt-v4 keeps float and spectrum textures in
/// separate name spaces; so do we).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Textures {
    /// Float textures.
    pub float: Vec<NamedTexture<f32>>,
    /// Spectrum (RGB) textures.
    pub spectrum: Vec<NamedTexture<Rgb>>,
}

/// Values a texture can produce.
pub trait TexValue: Copy + fmt::Debug {
    /// `self * s`.
    fn scaled(self, s: f32) -> Self;
    /// `(1 − t) a + t b`.
    fn lerp(a: Self, b: Self, t: f32) -> Self;
    /// The value of an image texel.
    fn from_texel(c: Rgb) -> Self;
    /// Zero.
    fn zero() -> Self;
    /// The textures of this value type in `t`.
    fn table(t: &Textures) -> &[NamedTexture<Self>];
}

impl TexValue for f32 {
    fn scaled(self, s: f32) -> f32 {
        self * s
    }
    fn lerp(a: f32, b: f32, t: f32) -> f32 {
        (1.0 - t) * a + t * b
    }
    fn from_texel(c: Rgb) -> f32 {
        c.r
    }
    fn zero() -> f32 {
        0.0
    }
    fn table(t: &Textures) -> &[NamedTexture<f32>] {
        &t.float
    }
}

impl TexValue for Rgb {
    fn scaled(self, s: f32) -> Rgb {
        self * s
    }
    fn lerp(a: Rgb, b: Rgb, t: f32) -> Rgb {
        a * (1.0 - t) + b * t
    }
    fn from_texel(c: Rgb) -> Rgb {
        c
    }
    fn zero() -> Rgb {
        Rgb::ZERO
    }
    fn table(t: &Textures) -> &[NamedTexture<Rgb>] {
        &t.spectrum
    }
}

impl Textures {
    /// Number of textures of both kinds.
    pub fn len(&self) -> usize {
        self.float.len() + self.spectrum.len()
    }

    /// True when there are no textures.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Evaluates a parameter at `ctx` (a missing texture index gives zero).
    #[inline]
    pub fn eval<T: TexValue>(&self, p: Param<T>, ctx: &TexCtx) -> T {
        match p {
            Param::Const(v) => v,
            Param::Tex(i) => match T::table(self).get(i as usize) {
                Some(t) => self.eval_texture(&t.texture, ctx),
                None => T::zero(),
            },
        }
    }

    fn eval_texture<T: TexValue>(&self, t: &Texture<T>, ctx: &TexCtx) -> T {
        match t {
            Texture::Constant(v) => *v,
            Texture::Scale { tex, scale } => {
                let s = self.eval(*scale, ctx);
                if s == 0.0 {
                    T::zero()
                } else {
                    self.eval(*tex, ctx).scaled(s)
                }
            }
            Texture::Mix { tex1, tex2, amount } => self.blend(*tex1, *tex2, self.eval(*amount, ctx), ctx),
            Texture::Checkerboard { mapping, tex1, tex2 } => self.blend(*tex1, *tex2, mapping.weight(ctx), ctx),
            Texture::Image(m) => T::from_texel(m.eval(ctx)),
        }
    }

    /// `(1 − w) a + w b`, evaluating only what the weight needs (as pbrt).
    fn blend<T: TexValue>(&self, a: Param<T>, b: Param<T>, w: f32, ctx: &TexCtx) -> T {
        let va = if w != 1.0 { self.eval(a, ctx) } else { T::zero() };
        let vb = if w != 0.0 { self.eval(b, ctx) } else { T::zero() };
        T::lerp(va, vb, w)
    }

    /// An estimate of the parameter's mean over the surface (for diffuse
    /// approximations such as radiosity): image means, checkerboards half
    /// and half, products and mixes of the means.
    pub fn average<T: TexValue>(&self, p: Param<T>) -> T {
        match p {
            Param::Const(v) => v,
            Param::Tex(i) => match T::table(self).get(i as usize).map(|t| &t.texture) {
                None => T::zero(),
                Some(Texture::Constant(v)) => *v,
                Some(Texture::Scale { tex, scale }) => self.average(*tex).scaled(self.average(*scale)),
                Some(Texture::Mix { tex1, tex2, amount }) => {
                    T::lerp(self.average(*tex1), self.average(*tex2), self.average(*amount))
                }
                Some(Texture::Checkerboard { tex1, tex2, .. }) => {
                    T::lerp(self.average(*tex1), self.average(*tex2), 0.5)
                }
                Some(Texture::Image(m)) => {
                    let c = m.image.average() * m.scale;
                    let c = if m.invert { Rgb::ONE - c } else { c };
                    T::from_texel(Rgb::new(c.r.max(0.0), c.g.max(0.0), c.b.max(0.0)))
                }
            },
        }
    }

    /// The distinct images used by image textures.
    pub fn images(&self) -> Vec<Arc<TexImage>> {
        let mut out: Vec<Arc<TexImage>> = Vec::new();
        let maps = self
            .float
            .iter()
            .map(|t| &t.texture)
            .filter_map(|t| if let Texture::Image(m) = t { Some(m) } else { None })
            .chain(
                self.spectrum.iter().filter_map(|t| if let Texture::Image(m) = &t.texture { Some(m) } else { None }),
            );
        for m in maps {
            if !out.iter().any(|i| Arc::ptr_eq(i, &m.image)) {
                out.push(m.image.clone());
            }
        }
        out
    }

    /// Texture counts by class name (float and spectrum together).
    pub fn count_by_class(&self) -> std::collections::BTreeMap<&'static str, usize> {
        let mut m = std::collections::BTreeMap::new();
        for c in self
            .float
            .iter()
            .map(|t| t.texture.class_name())
            .chain(self.spectrum.iter().map(|t| t.texture.class_name()))
        {
            *m.entry(c).or_insert(0) += 1;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkerboard_scale_and_mix() {
        let mut t = Textures::default();
        let ctx = |u: f32, v: f32| TexCtx { p: Vec3::ZERO, uv: Vec2::new(u, v) };
        t.float.push(NamedTexture { name: "half".into(), texture: Texture::Constant(0.5) });
        t.spectrum.push(NamedTexture {
            name: "c".into(),
            texture: Texture::Checkerboard {
                mapping: CheckerMapping::D2(UvMapping { su: 2.0, ..UvMapping::default() }),
                tex1: Param::Const(Rgb::splat(0.1)),
                tex2: Param::Const(Rgb::splat(0.9)),
            },
        });
        t.spectrum.push(NamedTexture {
            name: "m".into(),
            texture: Texture::Mix { tex1: Param::Tex(0), tex2: Param::Const(Rgb::ONE), amount: Param::Tex(0) },
        });
        assert_eq!(t.eval::<Rgb>(Param::Tex(0), &ctx(0.25, 0.5)), Rgb::splat(0.1));
        assert_eq!(t.eval::<Rgb>(Param::Tex(0), &ctx(0.75, 0.5)), Rgb::splat(0.9));
        assert!((t.eval::<Rgb>(Param::Tex(1), &ctx(0.25, 0.5)).g - 0.55).abs() < 1e-6);
        assert!((t.average::<Rgb>(Param::Tex(0)).g - 0.5).abs() < 1e-6);
        assert_eq!(t.eval::<Rgb>(Param::Tex(7), &ctx(0.0, 0.0)), Rgb::ZERO);
        assert_eq!(t.count_by_class().get("checkerboard"), Some(&1));
    }
}
