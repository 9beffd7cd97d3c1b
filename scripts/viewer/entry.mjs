// What STEM.html's viewer uses of three.js, bundled into one classic script (npm run build).
export {
  Scene, PerspectiveCamera, WebGLRenderer, Group, Color, Matrix4, Vector3, Box3,
  AmbientLight, DirectionalLight, HemisphereLight,
  BoxGeometry, EdgesGeometry, LineSegments, LineBasicMaterial, BufferGeometry, Float32BufferAttribute,
  PlaneGeometry, Mesh, MeshBasicMaterial, MeshStandardMaterial, TextureLoader, SRGBColorSpace, DoubleSide,
  AxesHelper,
} from 'three';
export { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
