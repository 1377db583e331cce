"""Services: state that several parts share, requested with `ctx.require(ServiceClass)`."""
