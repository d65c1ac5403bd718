//! Parameter lists (`"type name" value` / `"type name" [ values ]`): parsing,
//! type checking and look-up.
//!
//! Values are checked against the declared type while parsing, so errors
//! point at the offending value. Look-ups follow pbrt: a parameter matches by
//! name and type, the last declaration wins, and directive parameters win
//! over `Attribute` defaults. A parameter of the right name but another type
//! is an error (pbrt would reject it as unused).

use std::cell::Cell;
use std::rc::Rc;

use super::lexer::{Lexer, Tok, Token};
use super::{Loc, Result};

/// A parameter type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum PType {
    Integer,
    Float,
    Point2,
    Vector2,
    Point3,
    Vector3,
    Normal,
    Rgb,
    Spectrum,
    Blackbody,
    Bool,
    String,
    Texture,
}

impl PType {
    /// Parses a type name as pbrt-v4 accepts it (plus the old aliases).
    fn parse(s: &str) -> Option<PType> {
        Some(match s {
            "integer" => PType::Integer,
            "float" => PType::Float,
            "point2" => PType::Point2,
            "vector2" => PType::Vector2,
            "point3" | "point" => PType::Point3,
            "vector3" | "vector" => PType::Vector3,
            "normal" | "normal3" => PType::Normal,
            "rgb" => PType::Rgb,
            "spectrum" => PType::Spectrum,
            "blackbody" => PType::Blackbody,
            "bool" => PType::Bool,
            "string" => PType::String,
            "texture" => PType::Texture,
            _ => return None,
        })
    }

    /// Canonical name.
    pub fn name(self) -> &'static str {
        match self {
            PType::Integer => "integer",
            PType::Float => "float",
            PType::Point2 => "point2",
            PType::Vector2 => "vector2",
            PType::Point3 => "point3",
            PType::Vector3 => "vector3",
            PType::Normal => "normal",
            PType::Rgb => "rgb",
            PType::Spectrum => "spectrum",
            PType::Blackbody => "blackbody",
            PType::Bool => "bool",
            PType::String => "string",
            PType::Texture => "texture",
        }
    }

    fn is_numeric(self) -> bool {
        matches!(
            self,
            PType::Float
                | PType::Point2
                | PType::Vector2
                | PType::Point3
                | PType::Vector3
                | PType::Normal
                | PType::Rgb
                | PType::Blackbody
        )
    }
}

/// Parameter values, already checked against the type.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Values {
    /// Numbers (all numeric types except `integer`; `spectrum` samples).
    Nums(Vec<f64>),
    /// Integers (`integer`).
    Ints(Vec<i32>),
    /// Strings (`string`, `texture`, named `spectrum`).
    Strs(Vec<String>),
    /// Booleans (`bool`).
    Bools(Vec<bool>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::Nums(v) => v.len(),
            Values::Ints(v) => v.len(),
            Values::Strs(v) => v.len(),
            Values::Bools(v) => v.len(),
        }
    }
}

/// One declared parameter.
#[derive(Debug)]
pub(crate) struct Param {
    /// Type.
    pub ty: PType,
    /// Type as written (for messages).
    pub ty_written: String,
    /// Name.
    pub name: String,
    /// Location of the declaration string.
    pub loc: Loc,
    /// Values.
    pub values: Values,
    used: Cell<bool>,
}

impl Param {
    /// The numbers of a numeric parameter (empty for others).
    pub fn nums(&self) -> &[f64] {
        match &self.values {
            Values::Nums(v) => v,
            _ => &[],
        }
    }
    /// The strings of a string-valued parameter (empty for others).
    pub fn strs(&self) -> &[String] {
        match &self.values {
            Values::Strs(v) => v,
            _ => &[],
        }
    }
    /// The integers of an `integer` parameter (empty for others).
    pub fn ints(&self) -> &[i32] {
        match &self.values {
            Values::Ints(v) => v,
            _ => &[],
        }
    }
    fn count_error(&self, want: &str) -> super::SceneError {
        let got = self.values.len();
        if got == 0 {
            self.loc.error(format!("parameter {:?} has no values", self.name))
        } else {
            self.loc.error(format!("{} parameter {:?} needs {want}, got {got}", self.ty_written, self.name))
        }
    }
}

/// Parses the parameter list that follows a directive: declarations until
/// the next token that is not a quoted string.
pub(crate) fn parse_params(lex: &mut Lexer) -> Result<Vec<Rc<Param>>> {
    let mut out = Vec::new();
    loop {
        match lex.peek()? {
            Some(Token { tok: Tok::Str(_), .. }) => {}
            _ => return Ok(out),
        }
        let Some(decl_tok) = lex.next()? else { return Ok(out) };
        let loc = lex.loc(&decl_tok);
        let Tok::Str(decl) = decl_tok.tok else { return Ok(out) };
        let parts: Vec<&str> = decl.split([' ', '\t']).filter(|p| !p.is_empty()).collect();
        let [ty_written, name] = parts[..] else {
            return Err(loc.error(format!("malformed parameter declaration {decl:?}: expected \"type name\"")));
        };
        let Some(ty) = PType::parse(ty_written) else {
            return Err(loc.error(format!("unknown parameter type {ty_written:?} for parameter {name:?}")));
        };
        let mut acc = Acc { ty, ty_written, name, values: None };
        let first = lex.next()?;
        match first {
            None => {
                return Err(lex
                    .here()
                    .error(format!("unexpected end of file: expected a value for parameter {name:?}")))
            }
            Some(Token { tok: Tok::Open, .. }) => loop {
                let Some(t) = lex.next()? else {
                    return Err(lex
                        .here()
                        .error(format!("unexpected end of file in the values of parameter {name:?} (missing \"]\")")));
                };
                match t.tok {
                    Tok::Close => break,
                    Tok::Open => {
                        return Err(lex.loc(&t).error(format!("unexpected \"[\" in the values of parameter {name:?}")))
                    }
                    _ => acc.add(lex, &t)?,
                }
            },
            Some(t @ Token { tok: Tok::Close, .. }) => {
                return Err(lex.loc(&t).error(format!("unexpected \"]\": expected a value for parameter {name:?}")))
            }
            Some(t) => acc.add(lex, &t)?,
        }
        let values = acc.values.unwrap_or_else(|| empty_values(ty));
        let param = Param {
            ty,
            ty_written: ty_written.to_string(),
            name: name.to_string(),
            loc,
            values,
            used: Cell::new(false),
        };
        check_count(&param)?;
        out.push(Rc::new(param));
    }
}

fn empty_values(ty: PType) -> Values {
    match ty {
        PType::Integer => Values::Ints(Vec::new()),
        PType::Bool => Values::Bools(Vec::new()),
        PType::String | PType::Texture => Values::Strs(Vec::new()),
        _ => Values::Nums(Vec::new()),
    }
}

/// Checks the number of values a type needs per item.
fn check_count(p: &Param) -> Result<()> {
    let n = p.values.len();
    let ok = match (p.ty, &p.values) {
        (PType::Point2 | PType::Vector2, _) => n.is_multiple_of(2),
        (PType::Point3 | PType::Vector3 | PType::Normal, _) => n.is_multiple_of(3),
        (PType::Rgb, _) => n == 3,
        (PType::Blackbody, _) => n == 1,
        (PType::Spectrum, Values::Nums(_)) => n.is_multiple_of(2),
        _ => true,
    };
    if ok {
        return Ok(());
    }
    Err(match p.ty {
        PType::Point2 | PType::Vector2 => p.count_error("a multiple of 2 values"),
        PType::Point3 | PType::Vector3 | PType::Normal => p.count_error("a multiple of 3 values"),
        PType::Rgb => p.count_error("3 values"),
        PType::Blackbody => p.count_error("1 value (a temperature in Kelvin)"),
        _ => p.count_error("(wavelength, value) pairs"),
    })
}

/// Accumulates the values of one parameter.
struct Acc<'a> {
    ty: PType,
    ty_written: &'a str,
    name: &'a str,
    values: Option<Values>,
}

/// Parses a number as pbrt does (decimal, optional sign, fraction, exponent)
/// and requires it to be finite in single precision.
pub(crate) fn parse_number(w: &str) -> Option<std::result::Result<f64, ()>> {
    let ok_chars = w.bytes().all(|c| c.is_ascii_digit() || matches!(c, b'+' | b'-' | b'.' | b'e' | b'E'));
    let is_special = {
        let l = w.trim_start_matches(['+', '-']).to_ascii_lowercase();
        l == "nan" || l == "inf" || l == "infinity"
    };
    if !ok_chars && !is_special {
        return None;
    }
    let v: f64 = w.parse().ok()?;
    if v.is_finite() && (v as f32).is_finite() {
        Some(Ok(v))
    } else {
        Some(Err(()))
    }
}

fn parse_int(w: &str) -> Option<std::result::Result<i32, ()>> {
    let digits = w.strip_prefix(['+', '-']).unwrap_or(w);
    if digits.is_empty() || !digits.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    Some(w.parse::<i32>().map_err(|_| ()))
}

impl Acc<'_> {
    fn add(&mut self, lex: &Lexer, t: &Token) -> Result<()> {
        let loc = lex.loc(t);
        let (ty, tyw, name) = (self.ty, self.ty_written, self.name);
        let not_finite = || loc.error(format!("parameter {name:?} is not finite"));
        match self.ty {
            PType::Integer => {
                let expected = || loc.error(format!("expected an integer for {tyw} parameter {name:?}"));
                let v = match &t.tok {
                    Tok::Word(w) => match parse_int(w) {
                        Some(Ok(v)) => v,
                        Some(Err(())) => {
                            return Err(loc.error(format!("integer value {w} is out of range for parameter {name:?}")))
                        }
                        None => return Err(expected()),
                    },
                    _ => return Err(expected()),
                };
                match &mut self.values {
                    Some(Values::Ints(x)) => x.push(v),
                    _ => self.values = Some(Values::Ints(vec![v])),
                }
            }
            _ if ty.is_numeric() => {
                let v = match &t.tok {
                    Tok::Word(w) => match parse_number(w) {
                        Some(Ok(v)) => v,
                        Some(Err(())) => return Err(not_finite()),
                        None => return Err(loc.error(format!("expected a number for {tyw} parameter {name:?}"))),
                    },
                    _ => return Err(loc.error(format!("expected a number for {tyw} parameter {name:?}"))),
                };
                self.push_num(v);
            }
            PType::Bool => {
                let v = match &t.tok {
                    Tok::Word(w) | Tok::Str(w) if w == "true" => true,
                    Tok::Word(w) | Tok::Str(w) if w == "false" => false,
                    _ => return Err(loc.error(format!("expected true or false for {tyw} parameter {name:?}"))),
                };
                match &mut self.values {
                    Some(Values::Bools(x)) => x.push(v),
                    _ => self.values = Some(Values::Bools(vec![v])),
                }
            }
            PType::String | PType::Texture => match &t.tok {
                Tok::Str(s) => self.push_str(s),
                _ => return Err(loc.error(format!("expected a quoted string for {tyw} parameter {name:?}"))),
            },
            _ => {
                // spectrum: (wavelength, value) pairs, or names of spectra / files
                match (&t.tok, &self.values) {
                    (Tok::Str(s), None | Some(Values::Strs(_))) => self.push_str(s),
                    (Tok::Word(w), None | Some(Values::Nums(_))) => match parse_number(w) {
                        Some(Ok(v)) => self.push_num(v),
                        Some(Err(())) => return Err(not_finite()),
                        None => {
                            return Err(loc.error(format!("expected a number or a string for {tyw} parameter {name:?}")))
                        }
                    },
                    (Tok::Str(_) | Tok::Word(_), _) => {
                        return Err(loc.error(format!("cannot mix numbers and strings in {tyw} parameter {name:?}")))
                    }
                    _ => return Err(loc.error(format!("expected a number or a string for {tyw} parameter {name:?}"))),
                }
            }
        }
        Ok(())
    }

    fn push_num(&mut self, v: f64) {
        match &mut self.values {
            Some(Values::Nums(x)) => x.push(v),
            _ => self.values = Some(Values::Nums(vec![v])),
        }
    }

    fn push_str(&mut self, s: &str) {
        match &mut self.values {
            Some(Values::Strs(x)) => x.push(s.to_string()),
            _ => self.values = Some(Values::Strs(vec![s.to_string()])),
        }
    }
}

/// The parameters of one directive plus the `Attribute` defaults that apply.
pub(crate) struct ParamList {
    own: Vec<Rc<Param>>,
    attrs: Vec<Rc<Param>>,
}

fn type_list(types: &[PType]) -> String {
    let names: Vec<&str> = types.iter().map(|t| t.name()).collect();
    match names.as_slice() {
        [] => String::new(),
        [one] => one.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

impl ParamList {
    /// A list of the directive's own parameters and attribute defaults.
    pub fn new(own: Vec<Rc<Param>>, attrs: &[Rc<Param>]) -> ParamList {
        ParamList { own, attrs: attrs.to_vec() }
    }

    /// The parameter called `name` if it has one of the `types`.
    ///
    /// Errors when the directive itself declares `name` with another type.
    pub fn find(&self, name: &str, types: &[PType]) -> Result<Option<&Param>> {
        if let Some(p) = self.own.iter().rev().find(|p| p.name == name) {
            if !types.contains(&p.ty) {
                return Err(p.loc.error(format!(
                    "parameter {name:?} has type {}; expected {}",
                    p.ty_written,
                    type_list(types)
                )));
            }
            for q in self.own.iter().filter(|q| q.name == name) {
                q.used.set(true);
            }
            return Ok(Some(p));
        }
        Ok(self.attrs.iter().rev().find(|p| p.name == name && types.contains(&p.ty)).map(|p| &**p))
    }

    fn one(&self, name: &str, ty: PType) -> Result<Option<&Param>> {
        match self.find(name, &[ty])? {
            Some(p) if p.values.len() == 1 => Ok(Some(p)),
            Some(p) => Err(p.count_error("exactly 1 value")),
            None => Ok(None),
        }
    }

    /// A single `float`.
    pub fn float(&self, name: &str, default: f64) -> Result<f64> {
        Ok(self.one(name, PType::Float)?.and_then(|p| p.nums().first().copied()).unwrap_or(default))
    }

    /// A single `float` if given, with its location.
    pub fn float_opt(&self, name: &str) -> Result<Option<(f64, Loc)>> {
        Ok(self.one(name, PType::Float)?.and_then(|p| p.nums().first().map(|&v| (v, p.loc.clone()))))
    }

    /// A single `integer`.
    pub fn int(&self, name: &str, default: i32) -> Result<i32> {
        Ok(self.int_opt(name)?.map_or(default, |(v, _)| v))
    }

    /// A single `integer` if given, with its location.
    pub fn int_opt(&self, name: &str) -> Result<Option<(i32, Loc)>> {
        Ok(self.one(name, PType::Integer)?.and_then(|p| p.ints().first().map(|&v| (v, p.loc.clone()))))
    }

    /// A single `bool`.
    pub fn bool(&self, name: &str, default: bool) -> Result<bool> {
        Ok(self.bool_opt(name)?.map_or(default, |(v, _)| v))
    }

    /// A single `bool` if given, with its location.
    pub fn bool_opt(&self, name: &str) -> Result<Option<(bool, Loc)>> {
        Ok(match self.one(name, PType::Bool)? {
            Some(Param { values: Values::Bools(v), loc, .. }) => v.first().map(|&b| (b, loc.clone())),
            _ => None,
        })
    }

    /// A single `string`.
    pub fn string(&self, name: &str, default: &str) -> Result<String> {
        Ok(self.string_opt(name)?.map_or_else(|| default.to_string(), |(s, _)| s))
    }

    /// A single `string` if given, with its location.
    pub fn string_opt(&self, name: &str) -> Result<Option<(String, Loc)>> {
        Ok(self.one(name, PType::String)?.and_then(|p| p.strs().first().map(|s| (s.clone(), p.loc.clone()))))
    }

    /// All values of a numeric parameter of type `ty` (any count the type allows).
    pub fn nums(&self, name: &str, ty: PType) -> Result<Option<&Param>> {
        self.find(name, &[ty])
    }

    /// Marks every parameter of the directive as used.
    pub fn mark_all_used(&self) {
        for p in &self.own {
            p.used.set(true);
        }
    }

    /// Marks `names` as used without reading them (accepted and ignored).
    pub fn ignore(&self, names: &[&str]) {
        for p in self.own.iter().filter(|p| names.contains(&p.name.as_str())) {
            p.used.set(true);
        }
    }

    /// Adds an "unused parameter" warning for every directive parameter
    /// that was never looked up.
    pub fn report_unused(&self, warnings: &mut Vec<String>) {
        for p in self.own.iter().filter(|p| !p.used.get()) {
            warnings.push(p.loc.warning(format!("unused parameter {:?}", format!("{} {}", p.ty_written, p.name))));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Vec<Rc<Param>>> {
        let mut lex = Lexer::new(s.as_bytes(), "p".into())?;
        parse_params(&mut lex)
    }

    fn err(s: &str) -> String {
        parse(s).map(|_| ()).unwrap_err().to_string()
    }

    #[test]
    fn parses_values_of_each_kind() {
        let p = parse(
            "\"integer n\" [1 -2 +3] \"float f\" 2.5 \"point P\" [0 1 2] \"bool b\" \"true\" \"bool c\" false \
             \"string s\" \"x\" \"spectrum sp\" [300 1 800 2] \"spectrum named\" \"metal-Cu-eta\" Shape",
        )
        .unwrap();
        assert_eq!(p.len(), 8);
        assert_eq!(p[0].values, Values::Ints(vec![1, -2, 3]));
        assert_eq!(p[1].values, Values::Nums(vec![2.5]));
        assert_eq!(p[2].ty, PType::Point3);
        assert_eq!(p[3].values, Values::Bools(vec![true]));
        assert_eq!(p[4].values, Values::Bools(vec![false]));
        assert_eq!(p[5].values, Values::Strs(vec!["x".into()]));
        assert_eq!(p[6].values, Values::Nums(vec![300.0, 1.0, 800.0, 2.0]));
        assert_eq!(p[7].values, Values::Strs(vec!["metal-Cu-eta".into()]));
    }

    #[test]
    fn value_errors() {
        assert_eq!(err("\"float fov\" [\"abc\"]"), "p:1:14: expected a number for float parameter \"fov\"");
        assert_eq!(err("\"float fov\" abc"), "p:1:13: expected a number for float parameter \"fov\"");
        assert_eq!(err("\"float x\" [1 nan]"), "p:1:14: parameter \"x\" is not finite");
        assert_eq!(err("\"float x\" -inf"), "p:1:11: parameter \"x\" is not finite");
        assert_eq!(err("\"float x\" 1e39"), "p:1:11: parameter \"x\" is not finite");
        assert_eq!(err("\"integer i\" 1.5"), "p:1:13: expected an integer for integer parameter \"i\"");
        assert_eq!(
            err("\"integer i\" 3000000000"),
            "p:1:13: integer value 3000000000 is out of range for parameter \"i\""
        );
        assert_eq!(err("\"rgb L\" [1 2]"), "p:1:1: rgb parameter \"L\" needs 3 values, got 2");
        assert_eq!(err("\"point3 P\" [1 2 3 4]"), "p:1:1: point3 parameter \"P\" needs a multiple of 3 values, got 4");
        assert_eq!(err("\"colour c\" 1"), "p:1:1: unknown parameter type \"colour\" for parameter \"c\"");
        assert_eq!(err("\"float\" 1"), "p:1:1: malformed parameter declaration \"float\": expected \"type name\"");
        assert_eq!(err("\"bool b\" 1"), "p:1:10: expected true or false for bool parameter \"b\"");
        assert_eq!(err("\"string s\" x"), "p:1:12: expected a quoted string for string parameter \"s\"");
        assert_eq!(
            err("\"spectrum s\" [1 \"a\"]"),
            "p:1:17: cannot mix numbers and strings in spectrum parameter \"s\""
        );
        assert_eq!(
            err("\"float f\" [1 2"),
            "p:1:15: unexpected end of file in the values of parameter \"f\" (missing \"]\")"
        );
        assert_eq!(err("\"float f\""), "p:1:10: unexpected end of file: expected a value for parameter \"f\"");
        assert_eq!(err("\"float f\" ]"), "p:1:11: unexpected \"]\": expected a value for parameter \"f\"");
    }

    #[test]
    fn numbers_parse_like_pbrt() {
        for (w, v) in
            [(".5", 0.5), ("5.", 5.0), ("+.5", 0.5), ("-1e-3", -1e-3), ("1E3", 1e3), ("-0", 0.0), ("007", 7.0)]
        {
            assert_eq!(parse_number(w), Some(Ok(v)), "{w}");
        }
        for w in ["1e", "e5", "--1", "0x10", "1.2.3", ".", "+", "true", "1,5"] {
            assert_eq!(parse_number(w), None, "{w}");
        }
        for w in ["nan", "NaN", "inf", "-Inf", "+infinity", "1e400", "-3.5e38"] {
            assert_eq!(parse_number(w), Some(Err(())), "{w}");
        }
    }

    #[test]
    fn lookup_rules() {
        let attrs = parse("\"float a\" 1 \"float b\" 2").unwrap();
        let own = parse("\"float a\" 3 \"float a\" 4 \"integer n\" [1 2] \"float z\" 0").unwrap();
        let l = ParamList::new(own, &attrs);
        assert_eq!(l.float("a", 0.0).unwrap(), 4.0);
        assert_eq!(l.float("b", 0.0).unwrap(), 2.0);
        assert_eq!(l.float("c", 7.0).unwrap(), 7.0);
        assert_eq!(
            l.int("n", 0).unwrap_err().to_string(),
            "p:1:25: integer parameter \"n\" needs exactly 1 value, got 2"
        );
        assert_eq!(l.int("a", 0).unwrap_err().to_string(), "p:1:13: parameter \"a\" has type float; expected integer");
        let mut w = Vec::new();
        l.report_unused(&mut w);
        assert_eq!(w, vec!["p:1:43: unused parameter \"float z\"".to_string()]);
    }
}
