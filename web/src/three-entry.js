// esbuild entry: the parts of three.js the report uses, bundled into one global THREE.
export * from 'three';
