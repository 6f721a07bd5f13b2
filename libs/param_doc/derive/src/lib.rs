//! `#[derive(ParamDoc)]` for `limbact_param_doc`: on a struct with named fields it reads each
//! field's doc comment (required) and `#[param(...)]` attributes; on a fieldless enum it lists the
//! variants, whose serde names are the allowed values, and derives `FromStr` and `Display` from
//! those names. See the `limbact_param_doc` crate for the attributes.

use proc_macro::TokenStream;
use proc_macro2::TokenStream as Tokens;
use quote::{quote, ToTokens};
use syn::{parse_macro_input, Attribute, Data, DeriveInput, Expr, Fields, LitStr};

#[proc_macro_derive(ParamDoc, attributes(param))]
pub fn derive_param_doc(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    let out = match &input.data {
        Data::Struct(_) => derive_struct(&input),
        Data::Enum(_) => derive_enum(&input),
        Data::Union(_) => Err(syn::Error::new_spanned(
            &input.ident,
            "ParamDoc: unions are not parameters",
        )),
    };
    out.unwrap_or_else(syn::Error::into_compile_error).into()
}

/// What `#[param(...)]` says on a field (or in a `leaf(...)` inside one).
#[derive(Default)]
struct Meta {
    description: Option<String>,
    unit: Option<String>,
    min: Option<Expr>,
    max: Option<Expr>,
    live: Option<bool>,
    overrides: Vec<(String, Meta)>,
}

fn parse_meta_item(meta: &syn::meta::ParseNestedMeta, m: &mut Meta) -> syn::Result<()> {
    let p = &meta.path;
    if p.is_ident("live") {
        m.live = Some(true);
    } else if p.is_ident("read_only") {
        m.live = Some(false);
    } else if p.is_ident("unit") {
        m.unit = Some(meta.value()?.parse::<LitStr>()?.value());
    } else if p.is_ident("description") {
        m.description = Some(meta.value()?.parse::<LitStr>()?.value());
    } else if p.is_ident("min") {
        m.min = Some(meta.value()?.parse::<Expr>()?);
    } else if p.is_ident("max") {
        m.max = Some(meta.value()?.parse::<Expr>()?);
    } else if p.is_ident("leaf") {
        let content;
        syn::parenthesized!(content in meta.input);
        let path: LitStr = content.parse()?;
        let mut inner = Meta::default();
        if content.peek(syn::Token![,]) {
            content.parse::<syn::Token![,]>()?;
            let parser = syn::meta::parser(|nested| parse_meta_item(&nested, &mut inner));
            syn::parse::Parser::parse2(parser, content.parse::<Tokens>()?)?;
        }
        m.overrides.push((path.value(), inner));
    } else {
        return Err(meta.error(
            "ParamDoc: expected unit, min, max, live, read_only, description or leaf(\"name\", …)",
        ));
    }
    Ok(())
}

fn param_attrs(attrs: &[Attribute]) -> syn::Result<Meta> {
    let mut m = Meta::default();
    for a in attrs.iter().filter(|a| a.path().is_ident("param")) {
        a.parse_nested_meta(|meta| parse_meta_item(&meta, &mut m))?;
    }
    Ok(m)
}

fn check_range(m: &Meta, span: &dyn ToTokens) -> syn::Result<()> {
    if m.min.is_some() != m.max.is_some() {
        return Err(syn::Error::new_spanned(
            span,
            "ParamDoc: give both min and max (a ROS range has both ends) or neither",
        ));
    }
    for (_, o) in &m.overrides {
        check_range(o, span)?;
    }
    Ok(())
}

fn doc_text(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs.iter().filter(|a| a.path().is_ident("doc")) {
        if let syn::Meta::NameValue(nv) = &a.meta {
            if let Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Str(s),
                ..
            }) = &nv.value
            {
                lines.push(s.value().trim().to_string());
            }
        }
    }
    lines.join(" ").trim().to_string()
}

/// `#[serde(skip)]`-like and `#[serde(rename = "…")]` on a field.
fn serde_field(attrs: &[Attribute]) -> syn::Result<(bool, Option<String>)> {
    let (mut skip, mut rename) = (false, None);
    for a in attrs.iter().filter(|a| a.path().is_ident("serde")) {
        a.parse_nested_meta(|meta| {
            if meta.path.is_ident("skip") || meta.path.is_ident("skip_serializing") {
                skip = true;
            } else if meta.path.is_ident("rename") {
                rename = Some(meta.value()?.parse::<LitStr>()?.value());
            } else if meta.path.is_ident("flatten") {
                return Err(meta.error("ParamDoc: #[serde(flatten)] is not supported"));
            } else if meta.input.peek(syn::Token![=]) {
                let _: Expr = meta.value()?.parse()?;
            } else if meta.input.peek(syn::token::Paren) {
                let _content;
                syn::parenthesized!(_content in meta.input);
                let _: Tokens = _content.parse()?;
            }
            Ok(())
        })?;
    }
    Ok((skip, rename))
}

fn meta_tokens(m: &Meta, description: &str) -> Tokens {
    let unit = match &m.unit {
        Some(u) => quote!(::core::option::Option::Some(::std::string::String::from(#u))),
        None => quote!(::core::option::Option::None),
    };
    let range = match (&m.min, &m.max) {
        (Some(lo), Some(hi)) => {
            quote!(::core::option::Option::Some(((#lo) as f64, (#hi) as f64)))
        }
        _ => quote!(::core::option::Option::None),
    };
    let live = match m.live {
        Some(b) => quote!(::core::option::Option::Some(#b)),
        None => quote!(::core::option::Option::None),
    };
    let overrides = m.overrides.iter().map(|(path, o)| {
        let inner = meta_tokens(o, o.description.as_deref().unwrap_or(""));
        quote!((::std::string::String::from(#path), #inner))
    });
    quote! {
        ::limbact_param_doc::FieldMeta {
            description: ::std::string::String::from(#description),
            unit: #unit,
            range: #range,
            live: #live,
            overrides: ::std::vec![#(#overrides),*],
        }
    }
}

fn derive_struct(input: &DeriveInput) -> syn::Result<Tokens> {
    let ident = &input.ident;
    let Data::Struct(data) = &input.data else {
        unreachable!()
    };
    let Fields::Named(fields) = &data.fields else {
        return Err(syn::Error::new_spanned(
            ident,
            "ParamDoc: a parameter struct has named fields",
        ));
    };
    let own = param_attrs(&input.attrs)?;
    if own.unit.is_some() || own.min.is_some() || !own.overrides.is_empty() {
        return Err(syn::Error::new_spanned(
            ident,
            "ParamDoc: on a struct only live or read_only",
        ));
    }
    let struct_live = match own.live {
        Some(b) => quote!(::core::option::Option::Some(#b)),
        None => quote!(::core::option::Option::None),
    };
    let mut visits = Vec::new();
    for f in &fields.named {
        let (skip, rename) = serde_field(&f.attrs)?;
        if skip {
            continue;
        }
        let fname = f.ident.as_ref().expect("named");
        let name = rename.unwrap_or_else(|| fname.to_string());
        let description = doc_text(&f.attrs);
        if description.is_empty() {
            return Err(syn::Error::new_spanned(
                fname,
                format!("ParamDoc: parameter '{name}' has no doc comment; say what it is (the doc comment is its description in ros2 param describe and docs/parameters.md)"),
            ));
        }
        let m = param_attrs(&f.attrs)?;
        check_range(&m, fname)?;
        let meta = meta_tokens(&m, &description);
        let ty = &f.ty;
        visits.push(quote! {
            {
                let mut m = meta.child(#name, #meta);
                if m.live.is_none() {
                    m.live = #struct_live.or(meta.live);
                }
                <#ty as ::limbact_param_doc::ParamDoc>::leaves(&::limbact_param_doc::join(name, #name), &m, out);
            }
        });
    }
    let (impl_g, ty_g, where_g) = input.generics.split_for_impl();
    Ok(quote! {
        impl #impl_g ::limbact_param_doc::ParamDoc for #ident #ty_g #where_g {
            fn leaves(name: &str, meta: &::limbact_param_doc::FieldMeta, out: &mut ::std::vec::Vec<::limbact_param_doc::Leaf>) {
                #(#visits)*
            }
        }
    })
}

fn derive_enum(input: &DeriveInput) -> syn::Result<Tokens> {
    let ident = &input.ident;
    let Data::Enum(data) = &input.data else {
        unreachable!()
    };
    let mut variants = Vec::new();
    for v in &data.variants {
        if !matches!(v.fields, Fields::Unit) {
            return Err(syn::Error::new_spanned(
                v,
                "ParamDoc: an enum parameter has fieldless variants only",
            ));
        }
        let vi = &v.ident;
        variants.push(quote!(#ident::#vi));
    }
    Ok(quote! {
        impl ::limbact_param_doc::ParamChoice for #ident {
            fn variants() -> &'static [Self] {
                &[#(#variants),*]
            }
        }
        impl ::limbact_param_doc::ParamDoc for #ident {
            fn leaves(name: &str, meta: &::limbact_param_doc::FieldMeta, out: &mut ::std::vec::Vec<::limbact_param_doc::Leaf>) {
                let mut leaf = ::limbact_param_doc::Leaf::new(name, meta);
                leaf.choices = <Self as ::limbact_param_doc::ParamChoice>::choices();
                out.push(leaf);
            }
        }
        impl ::std::str::FromStr for #ident {
            type Err = ::limbact_param_doc::ChoiceError;
            fn from_str(s: &str) -> ::core::result::Result<Self, Self::Err> {
                <Self as ::limbact_param_doc::ParamChoice>::from_serde_name(s)
            }
        }
        impl ::std::fmt::Display for #ident {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(&<Self as ::limbact_param_doc::ParamChoice>::serde_name(self))
            }
        }
    })
}
