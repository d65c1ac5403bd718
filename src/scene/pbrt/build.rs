//! pbrt's scene-building state machine: graphics state, attribute stack,
//! named coordinate systems and materials, and the final [`Scene`].

use std::collections::HashMap;
use std::rc::Rc;

use glam::DMat4;

use super::params::{Param, ParamList};
use super::textures::TextureState;
use super::{lights, materials, shapes, Loc, Result};
use crate::light::LightDesc;
use crate::material::Material;
use crate::math::Mat4;
use crate::scene::{
    AreaEmission, CameraDesc, FilmSettings, Instance, IntegratorSettings, NamedMaterial, ObjectDef, SamplerSettings,
    Scene, SceneError, Shape,
};

/// Which of the two (motion-blur) transforms later transformation directives
/// affect (`ActiveTransform`).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Which {
    /// Both.
    All,
    /// The shutter-open transform.
    Start,
    /// The shutter-close transform.
    End,
}

/// Which material a shape uses.
#[derive(Clone, Debug)]
enum MatRef {
    /// A material slot (anonymous `Material`, or the default).
    Slot(usize),
    /// A `NamedMaterial`, resolved when the scene is finished (like pbrt).
    Named(String, Loc),
}

/// The attribute state pushed by `AttributeBegin`.
#[derive(Clone, Debug)]
pub(super) struct GraphicsState {
    /// Current transformation matrix at shutter open and close.
    pub ctm: [DMat4; 2],
    active: [bool; 2],
    /// `ReverseOrientation` parity.
    pub reverse_orientation: bool,
    material: MatRef,
    area_light: Option<AreaEmission>,
    shape_attrs: Vec<Rc<Param>>,
    light_attrs: Vec<Rc<Param>>,
    material_attrs: Vec<Rc<Param>>,
    texture_attrs: Vec<Rc<Param>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Block {
    Options,
    World,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PushKind {
    Attribute,
    Object,
}

#[derive(Debug)]
struct MaterialSlot {
    type_name: &'static str,
    material: Material,
    name: Option<String>,
    scene_index: Option<usize>,
    /// For `mix`: the names of its two materials, resolved when finishing.
    mix: Option<[String; 2]>,
    /// Where it was declared.
    loc: Loc,
    /// Being added to the scene (cycle detection for `mix`).
    visiting: bool,
}

/// What `Import` restores when the imported file ends.
pub(crate) struct ImportState {
    gs: GraphicsState,
    floor: usize,
}

/// An object definition being collected: name, shapes with their material
/// references, and where `ObjectBegin` was.
type ObjectEntry = (String, Vec<(Shape, MatRef)>, Loc);

/// Accumulates a scene while directives are read.
pub(crate) struct Builder {
    file: Rc<str>,
    /// Warnings so far (`file:line:col: text`).
    pub(super) warnings: Vec<String>,
    block: Block,
    pub(super) gs: GraphicsState,
    pushed: Vec<(GraphicsState, PushKind, Loc)>,
    push_floor: usize,
    named_coords: HashMap<String, [DMat4; 2]>,
    pub(super) camera: CameraDesc,
    pub(super) film: FilmSettings,
    pub(super) sampler: SamplerSettings,
    pub(super) integrator: IntegratorSettings,
    slots: Vec<MaterialSlot>,
    named: HashMap<String, usize>,
    shapes: Vec<(Shape, MatRef)>,
    lights: Vec<crate::light::LightDesc>,
    in_object: bool,
    /// Object definitions: name, shapes (with material refs), where defined.
    objects: Vec<ObjectEntry>,
    /// Object names to indices in `objects`.
    object_index: HashMap<String, usize>,
    /// `ObjectInstance` uses: name, placement, where (resolved at the end, as in pbrt-v4).
    instances: Vec<(String, Mat4, Loc)>,
    /// Whether the "area lights in instances are ignored" warning was given.
    warned_instance_light: bool,
    warned_transform_begin: bool,
    textures: TextureState,
    /// End of the top-level file, for errors found when finishing.
    pub(super) eof: Option<Loc>,
}

impl Builder {
    /// A builder with pbrt's defaults (diffuse 0.5 material, identity CTM).
    pub fn new(file: Rc<str>) -> Builder {
        let default_material = MaterialSlot {
            type_name: "diffuse",
            material: materials::default_material(),
            name: None,
            scene_index: None,
            mix: None,
            loc: Loc { file: file.clone(), line: 1, col: 1 },
            visiting: false,
        };
        Builder {
            file,
            warnings: Vec::new(),
            block: Block::Options,
            gs: GraphicsState {
                ctm: [DMat4::IDENTITY; 2],
                active: [true; 2],
                reverse_orientation: false,
                material: MatRef::Slot(0),
                area_light: None,
                shape_attrs: Vec::new(),
                light_attrs: Vec::new(),
                material_attrs: Vec::new(),
                texture_attrs: Vec::new(),
            },
            pushed: Vec::new(),
            push_floor: 0,
            named_coords: HashMap::new(),
            camera: CameraDesc::default(),
            film: FilmSettings::default(),
            sampler: SamplerSettings::default(),
            integrator: IntegratorSettings::default(),
            slots: vec![default_material],
            named: HashMap::new(),
            shapes: Vec::new(),
            lights: Vec::new(),
            in_object: false,
            objects: Vec::new(),
            object_index: HashMap::new(),
            instances: Vec::new(),
            warned_instance_light: false,
            warned_transform_begin: false,
            textures: TextureState::default(),
            eof: None,
        }
    }

    /// Adds a warning at `loc`.
    pub fn warn(&mut self, loc: &Loc, message: impl std::fmt::Display) {
        self.warnings.push(loc.warning(message));
    }

    /// Errors unless inside the world block (pbrt `VERIFY_WORLD`).
    pub fn require_world(&self, directive: &str, loc: &Loc) -> Result<()> {
        if self.block == Block::Options {
            return Err(loc.error(format!(
                "scene description must be inside the world block; {directive:?} is not allowed before WorldBegin"
            )));
        }
        Ok(())
    }

    /// Errors unless before `WorldBegin` (pbrt `VERIFY_OPTIONS`).
    pub(super) fn require_options(&self, directive: &str, loc: &Loc) -> Result<()> {
        if self.block == Block::World {
            return Err(loc.error(format!(
                "options cannot be set inside the world block; {directive:?} is not allowed after WorldBegin"
            )));
        }
        Ok(())
    }

    // ---- transforms -------------------------------------------------------

    fn for_active(&mut self, f: impl Fn(&DMat4) -> DMat4) {
        for i in 0..2 {
            if self.gs.active[i] {
                self.gs.ctm[i] = f(&self.gs.ctm[i]);
            }
        }
    }

    /// `ctm = ctm * m` for the active transforms.
    pub fn concat(&mut self, m: DMat4) {
        self.for_active(|c| *c * m);
    }

    /// `ctm = m` for the active transforms.
    pub fn set_transform(&mut self, m: DMat4) {
        self.for_active(|_| m);
    }

    /// `ActiveTransform`.
    pub fn active_transform(&mut self, which: Which) {
        self.gs.active = match which {
            Which::All => [true, true],
            Which::Start => [true, false],
            Which::End => [false, true],
        };
    }

    /// `TransformTimes` (accepted; motion blur is not rendered).
    pub fn transform_times(&mut self, start: f64, end: f64, loc: Loc) -> Result<()> {
        self.require_options("TransformTimes", &loc)?;
        if start > end {
            return Err(loc.error("TransformTimes start time is after the end time"));
        }
        Ok(())
    }

    /// `CoordinateSystem name`.
    pub fn coordinate_system(&mut self, name: String) {
        self.named_coords.insert(name, self.gs.ctm);
    }

    /// `CoordSysTransform name`.
    pub fn coord_sys_transform(&mut self, name: &str, loc: Loc) {
        match self.named_coords.get(name) {
            Some(m) => self.gs.ctm = *m,
            None => self.warn(&loc, format!("unknown coordinate system {name:?}; CoordSysTransform ignored")),
        }
    }

    /// Names the camera coordinate system (at `Camera`).
    pub(super) fn set_camera_coords(&mut self, world_from_camera: [DMat4; 2]) {
        self.named_coords.insert("camera".to_string(), world_from_camera);
    }

    // ---- blocks and attributes -------------------------------------------

    /// `WorldBegin`.
    pub fn world_begin(&mut self, loc: Loc) -> Result<()> {
        self.require_options("WorldBegin", &loc)?;
        self.block = Block::World;
        self.gs.ctm = [DMat4::IDENTITY; 2];
        self.gs.active = [true; 2];
        self.named_coords.insert("world".to_string(), self.gs.ctm);
        Ok(())
    }

    /// `AttributeBegin`.
    pub fn attribute_begin(&mut self, loc: Loc) -> Result<()> {
        self.require_world("AttributeBegin", &loc)?;
        self.pushed.push((self.gs.clone(), PushKind::Attribute, loc));
        Ok(())
    }

    /// `AttributeEnd`.
    pub fn attribute_end(&mut self, loc: Loc) -> Result<()> {
        self.require_world("AttributeEnd", &loc)?;
        if self.pushed.len() <= self.push_floor {
            return Err(loc.error("AttributeEnd without matching AttributeBegin"));
        }
        let Some((gs, kind, begin)) = self.pushed.pop() else {
            return Err(loc.error("AttributeEnd without matching AttributeBegin"));
        };
        if kind == PushKind::Object {
            return Err(loc.error(format!("mismatched nesting: ObjectBegin at {begin} is still open at AttributeEnd")));
        }
        self.gs = gs;
        Ok(())
    }

    /// `TransformBegin`: deprecated; pbrt-v4 treats it as `AttributeBegin`.
    pub fn transform_begin(&mut self, loc: Loc) -> Result<()> {
        if !self.warned_transform_begin {
            self.warned_transform_begin = true;
            self.warn(&loc, "TransformBegin/TransformEnd are deprecated; use AttributeBegin/AttributeEnd");
        }
        self.attribute_begin(loc)
    }

    /// `TransformEnd`: pbrt-v4 treats it as `AttributeEnd`.
    pub fn transform_end(&mut self, loc: Loc) -> Result<()> {
        self.attribute_end(loc)
    }

    /// `Attribute "target" params`: default parameters for later directives.
    pub fn attribute(&mut self, target: &str, params: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        match target {
            "shape" => self.gs.shape_attrs.extend(params),
            "light" => self.gs.light_attrs.extend(params),
            "material" => self.gs.material_attrs.extend(params),
            "medium" => self.warn(&loc, "Attribute \"medium\" is ignored: participating media are not supported yet"),
            "texture" => self.gs.texture_attrs.extend(params),
            _ => {
                return Err(loc.error(format!(
                    "unknown Attribute target {target:?}; expected \"shape\", \"light\", \"material\", \"medium\" or \"texture\""
                )))
            }
        }
        Ok(())
    }

    /// `ReverseOrientation`.
    pub fn reverse_orientation(&mut self, loc: Loc) -> Result<()> {
        self.require_world("ReverseOrientation", &loc)?;
        self.gs.reverse_orientation = !self.gs.reverse_orientation;
        Ok(())
    }

    /// Starts an `Import`: the imported file gets a copy of the graphics state.
    pub fn begin_import(&mut self) -> ImportState {
        let state = ImportState { gs: self.gs.clone(), floor: self.push_floor };
        self.push_floor = self.pushed.len();
        state
    }

    /// Ends an `Import` whose directive was at `loc`.
    pub fn end_import(&mut self, state: ImportState, loc: &Loc) -> Result<()> {
        if self.pushed.len() > self.push_floor {
            let open = self.pushed.last().map(|(_, _, l)| l.to_string()).unwrap_or_default();
            return Err(loc.error(format!("imported file ends inside the block opened at {open}")));
        }
        self.push_floor = state.floor;
        self.gs = state.gs;
        Ok(())
    }

    /// `ObjectBegin name`: later shapes (in the CTM's space, as pbrt-v4)
    /// belong to the object until `ObjectEnd`.
    pub fn object_begin(&mut self, name: &str, loc: Loc) -> Result<()> {
        self.require_world("ObjectBegin", &loc)?;
        if self.in_object {
            return Err(loc.error("ObjectBegin inside another object definition"));
        }
        if let Some(&i) = self.object_index.get(name) {
            let first = &self.objects[i].2;
            return Err(loc.error(format!("object {name:?} is already defined (at {first})")));
        }
        self.object_index.insert(name.to_string(), self.objects.len());
        self.objects.push((name.to_string(), Vec::new(), loc.clone()));
        self.pushed.push((self.gs.clone(), PushKind::Object, loc));
        self.in_object = true;
        Ok(())
    }

    /// `ObjectEnd`.
    pub fn object_end(&mut self, loc: Loc) -> Result<()> {
        self.require_world("ObjectEnd", &loc)?;
        if !self.in_object || self.pushed.len() <= self.push_floor {
            return Err(loc.error("ObjectEnd without matching ObjectBegin"));
        }
        let Some((gs, kind, begin)) = self.pushed.pop() else {
            return Err(loc.error("ObjectEnd without matching ObjectBegin"));
        };
        if kind == PushKind::Attribute {
            return Err(loc.error(format!("mismatched nesting: AttributeBegin at {begin} is still open at ObjectEnd")));
        }
        self.gs = gs;
        self.in_object = false;
        Ok(())
    }

    /// `ObjectInstance name`: places the object with the current CTM.
    pub fn object_instance(&mut self, name: &str, loc: Loc) -> Result<()> {
        self.require_world("ObjectInstance", &loc)?;
        if self.in_object {
            return Err(loc.error(format!(
                "ObjectInstance {name:?} inside an object definition (nested instancing is not supported)"
            )));
        }
        if self.gs.ctm[0] != self.gs.ctm[1] {
            self.warn(&loc, "animated transforms are not supported; the instance uses its shutter-open transform");
        }
        let m = self.gs.ctm[0].as_mat4();
        if !m.is_finite() || !(m.determinant() != 0.0) {
            return Err(loc.error(format!("ObjectInstance {name:?}: the transform is singular or not finite")));
        }
        self.instances.push((name.to_string(), m, loc));
        Ok(())
    }

    // ---- media, colour ----------------------------------------------------

    /// `ColorSpace name`.
    pub fn color_space(&mut self, name: &str, loc: Loc) {
        match name {
            "srgb" => {}
            "aces2065-1" | "rec2020" | "dci-p3" => {
                self.warn(&loc, format!("color space {name:?} is not supported; RGB values are interpreted as sRGB"))
            }
            _ => self.warn(&loc, format!("unknown color space {name:?}; ignored")),
        }
    }

    /// `MakeNamedMedium name params`.
    pub fn make_named_medium(&mut self, name: &str, params: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        drop(params);
        self.warn(&loc, format!("MakeNamedMedium {name:?} is ignored: participating media are not supported yet"));
        Ok(())
    }

    /// `MediumInterface inside [outside]`.
    pub fn medium_interface(&mut self, inside: &str, outside: &str, loc: Loc) -> Result<()> {
        if inside.is_empty() && outside.is_empty() {
            self.warn(&loc, "MediumInterface \"\" is ignored");
            return Ok(());
        }
        Err(loc.error(format!("participating media are not supported yet (MediumInterface {inside:?} {outside:?})")))
    }

    // ---- materials and lights ---------------------------------------------

    /// `Texture name type class params`.
    pub fn texture(&mut self, name: &str, ty: &str, class: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_world("Texture", &loc)?;
        let params = ParamList::new(own, &self.gs.texture_attrs);
        let ctm = self.gs.ctm[0];
        self.textures.define(name, ty, class, &params, &ctm, &loc, &mut self.warnings)?;
        params.report_unused(&mut self.warnings);
        Ok(())
    }

    /// Converts material parameters into a slot (a `mix` keeps its names).
    fn make_slot(&mut self, ty: &str, params: &ParamList, name: Option<String>, loc: Loc) -> Result<MaterialSlot> {
        let (type_name, material, mix) = if ty == "mix" {
            let (names, amount) = materials::mix_params(params, &loc, &self.textures)?;
            ("mix", Material::Mix { materials: [u32::MAX; 2], amount }, Some(names))
        } else {
            let (t, m) = materials::make_material(ty, params, &loc, &self.textures, &mut self.warnings)?;
            (t, m, None)
        };
        params.report_unused(&mut self.warnings);
        Ok(MaterialSlot { type_name, material, name, scene_index: None, mix, loc, visiting: false })
    }

    /// `Material type params`.
    pub fn material(&mut self, ty: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_world("Material", &loc)?;
        let params = ParamList::new(own, &self.gs.material_attrs);
        let slot = self.make_slot(ty, &params, None, loc)?;
        self.slots.push(slot);
        self.gs.material = MatRef::Slot(self.slots.len() - 1);
        Ok(())
    }

    /// `MakeNamedMaterial name "string type" ... params`.
    pub fn make_named_material(&mut self, name: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_world("MakeNamedMaterial", &loc)?;
        let params = ParamList::new(own, &self.gs.material_attrs);
        let Some((ty, _)) = params.string_opt("type")? else {
            return Err(loc.error(format!("named material {name:?} has no \"string type\" parameter")));
        };
        if self.named.contains_key(name) {
            return Err(loc.error(format!("named material {name:?} redefined")));
        }
        let slot = self.make_slot(&ty, &params, Some(name.to_string()), loc)?;
        self.slots.push(slot);
        self.named.insert(name.to_string(), self.slots.len() - 1);
        Ok(())
    }

    /// Adds slot `i` (and, for a mix, its materials) to the scene's
    /// material list on first use; returns its scene index.
    fn use_slot(&mut self, i: usize, materials: &mut Vec<NamedMaterial>) -> Result<usize> {
        let Some(slot) = self.slots.get_mut(i) else {
            return Err(SceneError::Invalid { message: "internal error: material slot out of range".into() });
        };
        if let Some(index) = slot.scene_index {
            return Ok(index);
        }
        if slot.visiting {
            return Err(slot.loc.error("mix material refers to itself (directly or through other mixes)"));
        }
        let index = materials.len();
        let name = slot.name.clone().unwrap_or_else(|| format!("{}#{index}", slot.type_name));
        materials.push(NamedMaterial { name, material: slot.material });
        let Some(names) = slot.mix.clone() else {
            slot.scene_index = Some(index);
            return Ok(index);
        };
        slot.visiting = true;
        let loc = slot.loc.clone();
        let mut parts = [0u32; 2];
        for (k, n) in names.iter().enumerate() {
            let Some(&j) = self.named.get(n) else {
                return Err(loc.error(format!("unknown named material {n:?} in mix")));
            };
            parts[k] = self.use_slot(j, materials)? as u32;
        }
        if let Material::Mix { materials: m, .. } = &mut materials[index].material {
            *m = parts;
        }
        let slot = &mut self.slots[i];
        slot.visiting = false;
        slot.scene_index = Some(index);
        Ok(index)
    }

    /// `NamedMaterial name`.
    pub fn named_material(&mut self, name: String, loc: Loc) -> Result<()> {
        self.require_world("NamedMaterial", &loc)?;
        self.gs.material = MatRef::Named(name, loc);
        Ok(())
    }

    /// `AreaLightSource type params`.
    pub fn area_light_source(&mut self, ty: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_world("AreaLightSource", &loc)?;
        let params = ParamList::new(own, &self.gs.light_attrs);
        self.gs.area_light = materials::make_area_light(ty, &params, &loc, &mut self.warnings)?;
        params.report_unused(&mut self.warnings);
        Ok(())
    }

    /// `LightSource type params` (point, spot, distant, infinite).
    pub fn light_source(&mut self, ty: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_world("LightSource", &loc)?;
        let params = ParamList::new(own, &self.gs.light_attrs);
        let light = lights::make_light(ty, &params, &self.gs.ctm[0], &loc, &mut self.warnings)?;
        params.report_unused(&mut self.warnings);
        self.lights.push(light);
        Ok(())
    }

    // ---- shapes ------------------------------------------------------------

    /// `Shape type params`.
    pub fn shape(&mut self, ty: &str, own: Vec<Rc<Param>>, loc: Loc) -> Result<()> {
        self.require_world("Shape", &loc)?;
        let params = ParamList::new(own, &self.gs.shape_attrs);
        let ctm = self.gs.ctm[0];
        let geom = shapes::make_shape(ty, &params, &ctm, self.gs.reverse_orientation, &loc, &mut self.warnings)?;
        params.report_unused(&mut self.warnings);
        if self.gs.ctm[0] != self.gs.ctm[1] {
            self.warn(&loc, "animated transforms are not supported; the shape uses its shutter-open transform");
        }
        let Some(g) = geom else { return Ok(()) };
        let mut emission = self.gs.area_light;
        if self.in_object && emission.is_some() {
            // pbrt-v4: "Area lights not supported with object instancing".
            if !self.warned_instance_light {
                self.warn(
                    &loc,
                    "area lights are not supported in object instances (as in pbrt-v4); the shape does not emit",
                );
                self.warned_instance_light = true;
            }
            emission = None;
        }
        // `texture alpha`: a cut-out evaluated per hit.
        let alpha_texture = match self.textures.float(&params, "alpha", 1.0)? {
            crate::texture::Param::Tex(i) => Some(i),
            crate::texture::Param::Const(_) => None,
        };
        if alpha_texture.is_some() && emission.is_some() {
            self.warn(&loc, "an alpha texture does not mask area-light emission; the whole shape emits");
        }
        let shape = Shape {
            mesh: g.mesh,
            material: 0,
            emission,
            origin: loc.to_string(),
            surface: g.surface,
            alpha: g.alpha,
            alpha_texture,
        };
        let entry = (shape, self.gs.material.clone());
        match self.objects.last_mut() {
            Some(obj) if self.in_object => obj.1.push(entry),
            _ => self.shapes.push(entry),
        }
        Ok(())
    }

    // ---- the end ------------------------------------------------------------

    /// Checks the end state and produces the scene.
    pub fn finish(mut self) -> Result<Scene> {
        let eof = self.eof.clone().unwrap_or(Loc { file: self.file.clone(), line: 1, col: 1 });
        if self.block != Block::World {
            return Err(eof.error("end of file before WorldBegin"));
        }
        if let Some((_, kind, begin)) = self.pushed.last() {
            return Err(begin.error(match kind {
                PushKind::Attribute => "AttributeBegin without matching AttributeEnd",
                PushKind::Object => "ObjectBegin without matching ObjectEnd",
            }));
        }
        let mut materials: Vec<NamedMaterial> = Vec::new();
        let mut shapes = Vec::with_capacity(self.shapes.len());
        for (shape, mref) in std::mem::take(&mut self.shapes) {
            shapes.push(self.resolve_material(shape, mref, &mut materials)?);
        }
        let mut objects = Vec::with_capacity(self.objects.len());
        for (name, list, _) in std::mem::take(&mut self.objects) {
            let mut obj = ObjectDef { name, shapes: Vec::with_capacity(list.len()) };
            for (shape, mref) in list {
                obj.shapes.push(self.resolve_material(shape, mref, &mut materials)?);
            }
            objects.push(obj);
        }
        let mut instances = Vec::with_capacity(self.instances.len());
        for (name, m, loc) in std::mem::take(&mut self.instances) {
            match self.object_index.get(&name) {
                Some(&object) => instances.push(Instance { object, world_from_object: m }),
                None => return Err(loc.error(format!("ObjectInstance of undefined object {name:?}"))),
            }
        }
        for (k, obj) in objects.iter().enumerate() {
            if obj.shapes.is_empty() {
                self.warnings
                    .push(format!("{}: object {:?} has no shapes; its instances are empty", self.file, obj.name));
            } else if !instances.iter().any(|i| i.object == k) {
                self.warnings.push(format!("{}: object {:?} is never instanced", self.file, obj.name));
            }
        }
        if shapes.is_empty() && instances.is_empty() && self.lights.is_empty() {
            return Err(SceneError::Invalid { message: "scene has no shapes".into() });
        }
        if !shapes.iter().any(|s| s.emission.is_some()) && self.lights.is_empty() {
            self.warnings.push(format!("{}: scene has no light sources; the image will be black", self.file));
        }
        if self.integrator.kind == crate::scene::IntegratorKind::Bdpt
            && self.lights.iter().any(|l| matches!(l, LightDesc::Distant { .. } | LightDesc::Infinite { .. }))
        {
            self.warnings.push(format!(
                "{}: integrator \"bdpt\" does not start light subpaths on distant or infinite lights; rendered with \"path\"",
                self.file
            ));
        }
        Ok(Scene {
            shapes,
            materials,
            camera: self.camera,
            film: self.film,
            sampler: self.sampler,
            integrator: self.integrator,
            lights: self.lights,
            warnings: self.warnings,
            textures: std::mem::take(&mut self.textures.store),
            objects,
            instances,
        })
    }

    /// Resolves a shape's material reference, adding the material to the
    /// scene on first use.
    fn resolve_material(
        &mut self,
        mut shape: Shape,
        mref: MatRef,
        materials: &mut Vec<NamedMaterial>,
    ) -> Result<Shape> {
        let slot_index = match mref {
            MatRef::Slot(i) => i,
            MatRef::Named(name, loc) => match self.named.get(&name) {
                Some(&i) => i,
                None => return Err(loc.error(format!("unknown named material {name:?}"))),
            },
        };
        shape.material = self.use_slot(slot_index, materials)?;
        Ok(shape)
    }
}
