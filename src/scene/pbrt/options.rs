//! Rendering options (the directives before `WorldBegin`): camera, film,
//! pixel filter, sampler, integrator, accelerator.

use std::rc::Rc;

use super::build::Builder;
use super::params::{PType, Param, ParamList};
use super::{transform, Loc, Result};
use crate::math::Vec2;
use crate::scene::{
    CameraDesc, FilmSettings, FilterDesc, IntegratorKind, IntegratorSettings, LightSamplerKind, SamplerKind,
    DEFAULT_RR_DEPTH,
};

/// A positive `integer` parameter.
fn positive_int(p: &ParamList, name: &str, default: u32) -> Result<u32> {
    match p.int_opt(name)? {
        None => Ok(default),
        Some((v, loc)) => u32::try_from(v)
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| loc.error(format!("{name:?} must be a positive integer, got {v}"))),
    }
}

/// A positive `float` parameter.
fn positive_float(p: &ParamList, name: &str, default: f64) -> Result<f64> {
    match p.float_opt(name)? {
        None => Ok(default),
        Some((v, _)) if v > 0.0 => Ok(v),
        Some((v, loc)) => Err(loc.error(format!("{name:?} must be positive, got {v}"))),
    }
}

impl Builder {
    /// `Camera type params`.
    pub fn camera(&mut self, name: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_options("Camera", &loc)?;
        match name {
            "perspective" => {}
            "orthographic" | "realistic" | "spherical" => {
                return Err(loc.error(format!("unsupported camera {name:?}")));
            }
            _ => return Err(loc.error(format!("unknown camera {name:?}"))),
        }
        let p = ParamList::new(own, &[]);
        let not_invertible = || loc.error("the camera transform (the CTM at Camera) is not invertible");
        let start = transform::inverse(&self.gs.ctm[0]).ok_or_else(not_invertible)?;
        let end = transform::inverse(&self.gs.ctm[1]).ok_or_else(not_invertible)?;
        self.set_camera_coords([start, end]);
        if start != end {
            self.warn(&loc, "animated camera transforms are not supported; using the shutter-open transform");
        }
        let world_from_camera = start.as_mat4();
        if !world_from_camera.is_finite() {
            return Err(not_invertible());
        }

        let fov = match p.float_opt("fov")? {
            None => 90.0,
            Some((v, _)) if v > 0.0 && v < 180.0 => v,
            Some((v, l)) => return Err(l.error(format!("\"fov\" must be between 0 and 180 degrees, got {v}"))),
        };
        if let Some((r, l)) = p.float_opt("lensradius")? {
            if r > 0.0 {
                self.warn(&l, "depth of field is not supported yet; \"lensradius\" ignored (pinhole camera)");
            }
        }
        p.float("focaldistance", 1e6)?;
        if let Some(sw) = p.nums("screenwindow", PType::Float)? {
            if sw.nums().len() != 4 {
                return Err(sw.loc.error(format!("\"screenwindow\" needs 4 values, got {}", sw.nums().len())));
            }
            self.warn(&sw.loc, "\"screenwindow\" is not supported; ignored");
        }
        if let Some((_, l)) = p.float_opt("frameaspectratio")? {
            self.warn(&l, "\"frameaspectratio\" is not supported; ignored");
        }
        let open = p.float("shutteropen", 0.0)?;
        let close = p.float("shutterclose", 1.0)?;
        if close <= open {
            return Err(loc.error("the camera shutter times imply that the shutter does not open"));
        }
        if close - open != 1.0 {
            self.warn(&loc, format!("the shutter interval ({}) scales exposure in pbrt; ignored", close - open));
        }
        p.report_unused(&mut self.warnings);
        self.camera = CameraDesc { world_from_camera, fov_degrees: fov as f32 };
        Ok(())
    }

    /// `Film type params`.
    pub fn film(&mut self, ty: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_options("Film", &loc)?;
        let p = ParamList::new(own, &[]);
        match ty {
            "rgb" => {}
            "gbuffer" => {
                self.warn(&loc, "film \"gbuffer\" is rendered as \"rgb\"");
                p.ignore(&["coordinatesystem"]);
            }
            "spectral" => {
                self.warn(&loc, "film \"spectral\" is rendered as \"rgb\"");
                p.ignore(&["nbuckets", "lambdamin", "lambdamax"]);
            }
            _ => return Err(loc.error(format!("unsupported film {ty:?}"))),
        }
        let xresolution = positive_int(&p, "xresolution", 1280)?;
        let yresolution = positive_int(&p, "yresolution", 720)?;
        let filename = p.string("filename", "pbrt.exr")?;
        let mut crop_window = [0.0, 1.0, 0.0, 1.0];
        if let Some(c) = p.nums("cropwindow", PType::Float)? {
            let &[x0, x1, y0, y1] = c.nums() else {
                return Err(c.loc.error(format!("\"cropwindow\" needs 4 values, got {}", c.nums().len())));
            };
            // pbrt orders and clamps the window to [0,1]².
            let cw = [x0.min(x1), x0.max(x1), y0.min(y1), y0.max(y1)].map(|v| v.clamp(0.0, 1.0) as f32);
            if cw[0] >= cw[1] || cw[2] >= cw[3] {
                return Err(c.loc.error("\"cropwindow\" is empty"));
            }
            crop_window = cw;
        }
        if let Some(pb) = p.find("pixelbounds", &[PType::Integer])? {
            let l = pb.loc.clone();
            self.warn(&l, "\"pixelbounds\" is not supported; ignored");
        }
        let ignored = "is not supported (exposure is fixed); ignored";
        if let Some((v, l)) = p.float_opt("iso")? {
            if v != 100.0 {
                self.warn(&l, format!("film \"iso\" {ignored}"));
            }
        }
        if let Some((v, l)) = p.float_opt("exposuretime")? {
            if v != 1.0 {
                self.warn(&l, format!("film \"exposuretime\" {ignored}"));
            }
        }
        if let Some((v, l)) = p.float_opt("whitebalance")? {
            if v != 0.0 {
                self.warn(&l, "film \"whitebalance\" is not supported; ignored");
            }
        }
        if let Some((v, l)) = p.string_opt("sensor")? {
            if v != "cie1931" {
                self.warn(&l, format!("film \"sensor\" {v:?} is not supported; ignored"));
            }
        }
        if let Some((v, l)) = p.float_opt("maxcomponentvalue")? {
            if v.is_finite() {
                self.warn(&l, "film \"maxcomponentvalue\" (sample clamping) is not supported; ignored");
            }
        }
        p.ignore(&["savefp16", "diagonal"]);
        p.report_unused(&mut self.warnings);
        let filter = self.film.filter;
        self.film = FilmSettings { xresolution, yresolution, filename, crop_window, filter };
        Ok(())
    }

    /// `PixelFilter type params`.
    pub fn pixel_filter(&mut self, name: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_options("PixelFilter", &loc)?;
        let p = ParamList::new(own, &[]);
        let radius = |default: f64| -> Result<Vec2> {
            let x = positive_float(&p, "xradius", default)?;
            let y = positive_float(&p, "yradius", default)?;
            Ok(Vec2::new(x as f32, y as f32))
        };
        let filter = match name {
            "box" => FilterDesc::Box { radius: radius(0.5)? },
            "triangle" => FilterDesc::Triangle { radius: radius(2.0)? },
            "gaussian" => {
                let radius = radius(1.5)?;
                let sigma = positive_float(&p, "sigma", 0.5)? as f32;
                FilterDesc::Gaussian { radius, sigma }
            }
            "mitchell" | "lanczos" => {
                self.warn(&loc, format!("filter {name:?} is rendered with a gaussian filter (radius 1.5, sigma 0.5)"));
                p.mark_all_used();
                FilterDesc::Gaussian { radius: Vec2::splat(1.5), sigma: 0.5 }
            }
            _ => return Err(loc.error(format!("unknown filter {name:?}"))),
        };
        p.report_unused(&mut self.warnings);
        self.film.filter = filter;
        Ok(())
    }

    /// `Sampler type params`.
    pub fn sampler(&mut self, name: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_options("Sampler", &loc)?;
        let p = ParamList::new(own, &[]);
        let kind = match name {
            "independent" => SamplerKind::Independent,
            "sobol" | "zsobol" | "paddedsobol" => SamplerKind::Sobol,
            "halton" | "pmj02bn" | "stratified" => {
                self.warn(&loc, format!("sampler {name:?} rendered with Owen-scrambled Sobol"));
                SamplerKind::Sobol
            }
            _ => return Err(loc.error(format!("unknown sampler {name:?}"))),
        };
        let spp = if name == "stratified" {
            let x = positive_int(&p, "xsamples", 4)?;
            let y = positive_int(&p, "ysamples", 4)?;
            p.ignore(&["jitter"]);
            match p.int_opt("pixelsamples")? {
                Some(_) => positive_int(&p, "pixelsamples", 16)?,
                None => x.checked_mul(y).ok_or_else(|| loc.error("xsamples * ysamples is too large"))?,
            }
        } else {
            positive_int(&p, "pixelsamples", 16)?
        };
        let seed = i64::from(p.int("seed", 0)?) as u64;
        p.ignore(&["randomize"]);
        p.report_unused(&mut self.warnings);
        self.sampler.kind = kind;
        self.sampler.spp = spp;
        self.sampler.seed = seed;
        Ok(())
    }

    /// `Integrator type params`.
    pub fn integrator(&mut self, name: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_options("Integrator", &loc)?;
        let p = ParamList::new(own, &[]);
        let (kind, substituted) = match name {
            "path" => (IntegratorKind::Path, false),
            "direct" => (IntegratorKind::Direct, false),
            "bdpt" => (IntegratorKind::Bdpt, false),
            "volpath" | "mlt" | "sppm" | "lightpath" | "simplepath" | "simplevolpath" | "randomwalk" => {
                self.warn(&loc, format!("integrator {name:?} is rendered with \"path\" (same converged image)"));
                (IntegratorKind::Path, true)
            }
            "ambientocclusion" | "aov" | "function" => {
                return Err(loc.error(format!("unsupported integrator {name:?}")));
            }
            _ => return Err(loc.error(format!("unknown integrator {name:?}"))),
        };
        let max_depth = match p.int_opt("maxdepth")? {
            None => 5,
            Some((v, l)) => {
                u32::try_from(v).map_err(|_| l.error(format!("\"maxdepth\" must not be negative, got {v}")))?
            }
        };
        // Not a pbrt-v4 parameter: Eclat's own (see `IntegratorSettings::rr_depth`).
        let rr_depth = match p.int_opt("rrdepth")? {
            None => DEFAULT_RR_DEPTH,
            Some((v, l)) => {
                u32::try_from(v).map_err(|_| l.error(format!("\"rrdepth\" must not be negative, got {v}")))?
            }
        };
        if let Some((true, l)) = p.bool_opt("regularize")? {
            self.warn(&l, "\"regularize\" is not supported; ignored");
        }
        let light_sampler = match p.string_opt("lightsampler")? {
            None => LightSamplerKind::Bvh,
            Some((s, l)) => match s.as_str() {
                "bvh" => LightSamplerKind::Bvh,
                "power" => LightSamplerKind::Power,
                "uniform" => {
                    self.warn(&l, "light sampler \"uniform\" is rendered with \"power\"");
                    LightSamplerKind::Power
                }
                other => {
                    return Err(
                        l.error(format!("unknown light sampler {other:?}; expected \"bvh\", \"power\" or \"uniform\""))
                    )
                }
            },
        };
        if kind == IntegratorKind::Bdpt {
            for name in ["visualizestrategies", "visualizeweights"] {
                if let Some((true, l)) = p.bool_opt(name)? {
                    self.warn(&l, format!("\"{name}\" is not supported; ignored"));
                }
            }
        }
        if substituted {
            p.mark_all_used();
        }
        p.report_unused(&mut self.warnings);
        self.integrator = IntegratorSettings { kind, max_depth, light_sampler, rr_depth };
        Ok(())
    }

    /// `Accelerator type params` (ours is always a BVH).
    pub fn accelerator(&mut self, name: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_options("Accelerator", &loc)?;
        drop(own);
        match name {
            "bvh" | "kdtree" => Ok(()),
            _ => Err(loc.error(format!("unknown accelerator {name:?}"))),
        }
    }
}
