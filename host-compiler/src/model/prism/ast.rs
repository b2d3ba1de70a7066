//! Syntax tree of a PRISM model file, with byte spans for diagnostics.
//!
//! One tree for every PRISM reader: the PRISM-games `csg` additions
//! ([`ModelType::Csg`], [`PlayerDecl`], commands with several actions in
//! [`Command::actions`]) are parsed for every file and refused by the
//! MDP/DTMC compiler, with their spans.

/// A byte range `start..end` in the source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Span {
    /// First byte.
    pub start: u32,
    /// One past the last byte.
    pub end: u32,
}

impl Span {
    /// The span `start..end` (offsets saturate at `u32::MAX`).
    pub fn new(start: usize, end: usize) -> Self {
        Span {
            start: u32::try_from(start).unwrap_or(u32::MAX),
            end: u32::try_from(end).unwrap_or(u32::MAX),
        }
    }

    /// The smallest span covering `self` and `other`.
    pub fn to(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    /// As a miette span.
    pub fn source_span(self) -> miette::SourceSpan {
        (
            self.start as usize,
            (self.end - self.start.min(self.end)) as usize,
        )
            .into()
    }
}

/// An identifier with its position.
#[derive(Debug, Clone, PartialEq)]
pub struct Ident {
    /// The name.
    pub name: String,
    /// Where it is written.
    pub span: Span,
}

/// An expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    /// What kind of expression.
    pub kind: ExprKind,
    /// Where it is written.
    pub span: Span,
}

/// The kinds of expressions.
#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    /// Integer literal.
    Int(i64),
    /// Double literal.
    Double(f64),
    /// `true` / `false`.
    Bool(bool),
    /// A constant, variable or formula name.
    Ident(String),
    /// A unary operator.
    Unary(UnOp, Box<Expr>),
    /// A binary operator.
    Binary(BinOp, Box<Expr>, Box<Expr>),
    /// `c ? a : b`.
    Ite(Box<Expr>, Box<Expr>, Box<Expr>),
    /// A built-in function call.
    Call(Func, Vec<Expr>),
}

/// Unary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnOp {
    /// `!`
    Not,
    /// `-`
    Neg,
}

/// Binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/` (always real division, as in PRISM)
    Div,
    /// `&`
    And,
    /// `|`
    Or,
    /// `=>`
    Implies,
    /// `<=>`
    Iff,
    /// `=`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
}

/// Built-in functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    /// `min(a, b, ...)`
    Min,
    /// `max(a, b, ...)`
    Max,
    /// `floor(x)`
    Floor,
    /// `ceil(x)`
    Ceil,
    /// `round(x)`
    Round,
    /// `pow(x, y)`
    Pow,
    /// `mod(i, n)`
    Mod,
    /// `log(x, b)`
    Log,
}

impl Func {
    /// The function called `name`, if it is a built-in.
    pub fn from_name(name: &str) -> Option<Func> {
        Some(match name {
            "min" => Func::Min,
            "max" => Func::Max,
            "floor" => Func::Floor,
            "ceil" => Func::Ceil,
            "round" => Func::Round,
            "pow" => Func::Pow,
            "mod" => Func::Mod,
            "log" => Func::Log,
            _ => return None,
        })
    }

    /// The allowed number of arguments: `(min, max)`.
    pub fn arity(self) -> (usize, usize) {
        match self {
            Func::Min | Func::Max => (1, usize::MAX),
            Func::Floor | Func::Ceil | Func::Round => (1, 1),
            Func::Pow | Func::Mod | Func::Log => (2, 2),
        }
    }
}

/// PRISM model types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelType {
    /// `mdp` / `nondeterministic`
    Mdp,
    /// `dtmc` / `probabilistic`
    Dtmc,
    /// `csg`: a PRISM-games concurrent stochastic game (read by the
    /// multi-agent front end only).
    Csg,
}

/// The declared type of a constant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstType {
    /// `int` (also the default when no type is written)
    Int,
    /// `double`
    Double,
    /// `bool`
    Bool,
}

/// `const [type] name [= expr];`
#[derive(Debug, Clone, PartialEq)]
pub struct ConstDecl {
    /// The constant's name.
    pub name: Ident,
    /// Its declared type.
    pub ty: ConstType,
    /// Its definition; `None` when it must come from `--const`.
    pub value: Option<Expr>,
    /// The whole declaration.
    pub span: Span,
}

/// The type of a state variable.
#[derive(Debug, Clone, PartialEq)]
pub enum VarType {
    /// `bool`
    Bool,
    /// `[low..high]`
    Int(Expr, Expr),
}

/// `name : type [init expr];`
#[derive(Debug, Clone, PartialEq)]
pub struct VarDecl {
    /// The variable's name.
    pub name: Ident,
    /// Its type.
    pub ty: VarType,
    /// Its initial value (default: low bound or `false`).
    pub init: Option<Expr>,
    /// The whole declaration.
    pub span: Span,
}

/// `name' = expr`
#[derive(Debug, Clone, PartialEq)]
pub struct Assign {
    /// The variable written.
    pub var: Ident,
    /// Its new value, evaluated in the source state.
    pub value: Expr,
    /// The whole assignment.
    pub span: Span,
}

/// `prob : assignments` (probability 1 when omitted), or Storm's interval
/// update `[lo, hi] : assignments`.
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// The probability expression (the lower bound `lo` of an interval).
    pub prob: Option<Expr>,
    /// The upper bound `hi` of an interval update (then `prob` is `lo`).
    pub upper: Option<Expr>,
    /// The assignments (empty for `true`).
    pub assigns: Vec<Assign>,
    /// The whole update.
    pub span: Span,
}

/// `[action] guard -> updates;` (or `[a1, a2] …` in a `csg`).
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// The action labels: none for `[]`, one for `[a]`; several
    /// (`[a1, a2]`, the command fires when all are chosen) only in `csg`
    /// models.
    pub actions: Vec<Ident>,
    /// The label `[…]` in the source.
    pub label_span: Span,
    /// The guard.
    pub guard: Expr,
    /// The probabilistic updates.
    pub updates: Vec<Update>,
    /// The whole command.
    pub span: Span,
}

/// `module name ... endmodule`
#[derive(Debug, Clone, PartialEq)]
pub struct Module {
    /// The module's name.
    pub name: Ident,
    /// Local variables.
    pub vars: Vec<VarDecl>,
    /// Guarded commands.
    pub commands: Vec<Command>,
}

/// `module name = base [old=new, ...] endmodule`
#[derive(Debug, Clone, PartialEq)]
pub struct Renamed {
    /// The new module's name.
    pub name: Ident,
    /// The module copied.
    pub base: Ident,
    /// Identifier substitutions.
    pub renames: Vec<(Ident, Ident)>,
    /// The whole declaration.
    pub span: Span,
}

/// A module definition, written out or by renaming.
#[derive(Debug, Clone, PartialEq)]
pub enum ModuleDef {
    /// Written out.
    Full(Module),
    /// Copied from another module with renaming.
    Renamed(Renamed),
}

/// `formula name = expr;`
#[derive(Debug, Clone, PartialEq)]
pub struct FormulaDecl {
    /// The formula's name.
    pub name: Ident,
    /// Its body, expanded where the name is used.
    pub body: Expr,
}

/// `label "name" = expr;`
#[derive(Debug, Clone, PartialEq)]
pub struct LabelDecl {
    /// The label's name (without quotes) and position.
    pub name: Ident,
    /// The state predicate.
    pub expr: Expr,
}

/// An item of a `player` block.
#[derive(Debug, Clone, PartialEq)]
pub enum PlayerItem {
    /// A module: the player owns the actions of its commands.
    Module(Ident),
    /// `[a]`: the player owns action `a`.
    Action(Ident),
}

/// `player name item, item, … endplayer` (PRISM-games `csg` only).
#[derive(Debug, Clone, PartialEq)]
pub struct PlayerDecl {
    /// The player's name.
    pub name: Ident,
    /// Its modules and actions, in source order.
    pub items: Vec<PlayerItem>,
    /// The whole block.
    pub span: Span,
}

/// A parsed PRISM model file.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    /// The model type and where it is written.
    pub model_type: ModelType,
    /// Span of the model type keyword (used for whole-model diagnostics).
    pub type_span: Span,
    /// Constants in declaration order.
    pub consts: Vec<ConstDecl>,
    /// Global variables.
    pub globals: Vec<VarDecl>,
    /// Formulas.
    pub formulas: Vec<FormulaDecl>,
    /// Labels.
    pub labels: Vec<LabelDecl>,
    /// Modules in declaration order.
    pub modules: Vec<ModuleDef>,
    /// `player … endplayer` blocks in declaration order (`csg` only).
    pub players: Vec<PlayerDecl>,
    /// `init ... endinit`, if present.
    pub init: Option<Expr>,
    /// Names of reward structures (parsed and otherwise ignored).
    pub rewards: Vec<Span>,
}
